"""`smc_phd`: the sequential Monte Carlo (particle) PHD filter of Vo, Singh & Doucet (IEEE
TAES 41(4), 2005), the family of the paper's DOA-AVS baseline (a particle PHD method; its
reference did not survive in our copy), with the force as control input.

Per step, particles x_i with weights w_i (sum = expected number of targets):
  predict   x_i <- F x_i + B u + G n_i sqrt(q),  n_i ~ N(0, I_3)   weights p_S w_i
            (Q = q G G^T has rank 3: three normals a particle; a lost step q + q_miss)
            (+ rho_b re-acquisition particles with total weight w_b while the mass is below
            the extraction threshold and the cloud has room: around this step's observations,
            N([z, v_a], diag(R, P_b,vel)) (measurement-driven birth, Ristic, Clark & Vo 2010),
            or from N(a, P_b) when the step has none, a = last estimate)
  update    w_i <- w_i [ (1 - p_D) + sum_z p_D g(z | x_i) / (kappa + sum_j p_D g(z | x_j) w_j) ]
  resample  systematic, to rho * clip(round(mass), 1, max_targets) particles of weight
            mass / N, or Gaussian re-seeding when the effective sample size is below
            reseed_ess of them (SmcPhd.reference_resample: how an outage is recovered from)
  estimate  the weighted mean and covariance, whenever the cloud has mass (extract:
            max_weight, one cut is held) or if its mass exceeds the extraction threshold

Code: the compiled chunk kernel (compiled/smc.py: the capacity rules and the layout of the
draws) is what `run`, `run_chunk` and `step` execute; `reference_init` / `reference_step`
(numpy, below; `reference()` runs whole streams with them) are its readable oracle, drawing
the very same random numbers (Philox4x32-10, draws.py, keyed by the trial's seed, counted by
step and particle: compiled.smc.smc_normals), so the two agree to rounding
(tests/test_compiled_smc.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, NAN33, ChunkFilter, FilterBase, StepOutput, seed_of
from stbphd_cli.filters.common import (
    RfsParams,
    birth_cov,
    clutter_intensity,
    needs_birth,
)
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs, advance
from stbphd_cli.filters.compiled.smc import (
    DISTINCT_MIN,
    SmcConstants,
    capacity,
    empty_state,
    psd_factor,
    smc_advance,
    smc_normals,
    smc_state,
    smc_uniform,
)
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class SmcPhdParams(RfsParams):
    name: str = "smc_phd"
    family: str = "Particle (SMC) PHD filter (Vo, Singh & Doucet 2005), DOA-AVS family"
    particles: int = param(2000, ge=10, le=10**7, doc="rho, per expected target")
    birth_particles: int = param(200, ge=1, le=10**7)
    reseed_ess: float = param(
        0.05,
        ge=0,
        lt=1,
        doc="re-seed the cloud from its Gaussian moments when the effective sample size falls "
        "below this fraction of the particles; 0: never",
    )
    max_targets: int = param(
        2,
        ge=1,
        le=1000,
        doc="capacity: the cloud is resampled to particles * min(max(1, round(mass)), "
        "max_targets) particles",
    )


@dataclass(frozen=True)
class SmcState:
    """Particles X (N, 6), weights w (N,), last control (3,), anchor (6,), the trial's seed
    and the steps taken k (the draws' step index)."""

    X: np.ndarray
    w: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    seed: int
    k: int


def systematic_resample(w: np.ndarray, n: int, u0: float) -> np.ndarray:
    """Indices of n systematic draws from normalised weights w, offset u0 in [0, 1)."""
    c = np.cumsum(w)
    c[-1] = 1.0
    return np.searchsorted(c, (u0 + np.arange(n)) / n)


@FILTERS.register("smc_phd")
@dataclass(frozen=True)
class SmcPhd(ChunkFilter):
    Params: ClassVar[type] = SmcPhdParams
    KERNEL: ClassVar = staticmethod(smc_advance)
    cap: ClassVar[int] = 1  # one estimate a step: the cloud's mean

    model: LinearModel
    q_miss: float  # sigma_miss^2: a lost step's noise is (q + q_miss) G G^T
    k: SmcConstants  # everything else, as the kernel reads it (compiled/smc.py)

    @classmethod
    def build(cls, p, model: LinearModel) -> "SmcPhd":
        _, logdet = np.linalg.slogdet(2 * np.pi * model.R)
        Pb = birth_cov(p)
        # birth around an observation: position spread R, velocity the birth spread
        Zb = np.block([[model.R, np.zeros((3, 3))], [np.zeros((3, 3)), Pb[3:, 3:]]])
        k = SmcConstants(
            model.kinematic,
            np.linalg.inv(model.R),
            -0.5 * logdet,
            np.linalg.cholesky(Pb),
            np.linalg.cholesky(Zb),
            float(p.p_survival),
            float(p.p_detect),
            clutter_intensity(p),
            float(p.birth_weight),
            int(p.particles),
            int(p.birth_particles),
            int(p.max_targets),
            float(p.reseed_ess),
            float(p.extract_threshold),
            p.extract == "max_weight",
        )
        return cls(model, float(p.missing_accel_std) ** 2, k)

    @property
    def particles(self) -> int:
        return self.k.particles

    @property
    def birth_particles(self) -> int:
        return self.k.birth_particles

    @property
    def max_targets(self) -> int:
        return self.k.max_targets

    # --- the compiled kernel (compiled/smc.py) ----------------------------------------------

    def constants(self) -> SmcConstants:
        return self.k

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None):
        """The prior of B trials in the kernel's layout (compiled/smc.py: smc_state)."""
        seeds = np.zeros(m0.shape[0], dtype=np.uint64) if seeds is None else seeds
        return smc_state(m0, P0, seeds, self.constants())

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> SmcState:
        """The prior (smc_state's), the seed drawn from rng as `run` draws it (seed_of)."""
        seed = seed_of(rng)
        st = self.initial_state(m0[None], P0, np.array([seed], dtype=np.uint64))
        n = int(st.n[0])
        return SmcState(st.X[0, :n].copy(), st.w[0, :n].copy(), np.zeros(3), m0.copy(), seed, 0)

    def step(self, s: SmcState, u: np.ndarray | None, Z: np.ndarray) -> tuple[SmcState, StepOutput]:
        """One step: the kernel on a one-step stream from the state."""
        Z = np.ascontiguousarray(np.asarray(Z, dtype=float).reshape(-1, 3))
        have, n = u is not None, s.w.size
        st = empty_state(1, self.constants())
        st.X[0, :n], st.w[0, :n], st.last_u[0], st.anchor[0] = s.X, s.w, s.last_u, s.anchor
        st.n[0], st.k[0] = n, s.k
        inp = ChunkInputs(
            (u if have else s.last_u).reshape(1, 1, 3),
            np.array([[have]]),
            Z,
            np.array([[0, Z.shape[0] if have else 0]], dtype=np.int64),
            self.noise(1),
            np.array([s.seed], dtype=np.uint64),
        )
        out = ChunkOutputs.empty(1, 1, 1)
        advance(self.KERNEL, self.model.tau, st, inp, self.constants(), out)
        n = int(st.n[0])
        state = SmcState(
            st.X[0, :n].copy(),
            st.w[0, :n].copy(),
            st.last_u[0].copy(),
            st.anchor[0].copy(),
            s.seed,
            int(st.k[0]),
        )
        n_est = int(out.n_est[0, 0])
        return state, StepOutput(out.est[0, 0, :n_est], out.est_cov[0, 0], np.nan, False, NAN3)

    # --- the reference: numpy, step by step (the kernel's test oracle) ----------------------

    def reference_init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> SmcState:
        """N(m0, P0) particles of weight 1 / N: the reseed stream's normals at step 0."""
        seed, N = seed_of(rng), self.particles
        E = smc_normals(seed, "reseed", 0, 6 * N).reshape(N, 6)
        X = m0 + E @ psd_factor(P0).T
        return SmcState(X, np.full(N, 1.0 / N), np.zeros(3), m0.copy(), seed, 0)

    def noise_factor(self, q: float) -> np.ndarray:
        """sqrt(q) G (6, 3): the factor of q G G^T."""
        return np.sqrt(q) * self.model.G

    def reference_resample(self, X: np.ndarray, wn: np.ndarray, n: int, seed: int, step: int):
        """n equally weighted particles (weights 1 / n) from X (N, 6) with normalised
        weights wn at step `step`: systematic resampling, or, when the effective sample size
        1 / sum wn^2 is below reseed_ess of n (after an outage the few particles near the
        data carry all the weight), Gaussian re-seeding from N(mean, cov) of the weighted
        cloud (Kotecha & Djuric 2003): the posterior's two moments kept, its diversity
        restored. At most 6 distinct particles left by resampling are roughened by one step
        of process noise (Gordon, Salmond & Smith 1993), so the cloud never collapses."""
        if 1.0 / np.sum(wn**2) < self.k.reseed_ess * n:
            mean = wn @ X
            d = X - mean
            E = smc_normals(seed, "reseed", step, 6 * n).reshape(n, 6)
            return mean + E @ psd_factor((d * wn[:, None]).T @ d).T, np.full(n, 1.0 / n)
        idx = systematic_resample(wn, n, smc_uniform(seed, step))
        X = X[idx]
        if np.unique(idx).size <= DISTINCT_MIN:
            E = smc_normals(seed, "roughen", step, 3 * n).reshape(n, 3)
            X = X + E @ self.noise_factor(self.model.q).T
        return X, np.full(n, 1.0 / n)

    def reference_step(
        self, s: SmcState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[SmcState, StepOutput]:
        """One step of the recursion (module docstring) in numpy."""
        mdl, kc, step, N = self.model, self.k, s.k + 1, s.w.size
        u_eff = s.last_u if u is None else u
        q = mdl.q if u is not None else mdl.q + self.q_miss
        E = smc_normals(s.seed, "noise", step, 3 * N).reshape(N, 3)
        X = s.X @ mdl.F.T + mdl.B @ u_eff + E @ self.noise_factor(q).T
        w = kc.p_survival * s.w
        mass = w.sum()
        nb = self.birth_particles
        if needs_birth(kc.birth_weight, mass, kc.extract) and N + nb <= capacity(kc):
            Eb = smc_normals(s.seed, "birth", step, 6 * nb).reshape(nb, 6)
            if u is not None and Z.shape[0]:
                # Measurement-driven birth (Ristic, Clark & Vo 2010): around this step's
                # observations, so a track lost far from the cut is found again.
                centres = np.hstack([Z, np.broadcast_to(s.anchor[3:], (Z.shape[0], 3))])
                Xb = centres[np.arange(nb) % Z.shape[0]] + Eb @ kc.L_zbirth.T
            else:
                Xb = s.anchor + Eb @ kc.L_birth.T
            X, w = np.vstack([X, Xb]), np.concatenate([w, np.full(nb, kc.birth_weight / nb)])
        if u is not None:
            factor = np.full(w.size, 1.0 - kc.p_detect)
            if Z.shape[0]:
                y = Z[:, None, :] - (X @ mdl.H.T)[None]  # (M, N, 3)
                g = np.exp(kc.log_norm - 0.5 * np.einsum("mnd,de,mne->mn", y, kc.R_inv, y))
                den = kc.kappa + kc.p_detect * (g @ w)  # (M,)
                factor += kc.p_detect * np.divide(
                    g, den[:, None], out=np.zeros_like(g), where=den[:, None] > 0
                ).sum(axis=0)
            w = w * factor
            mass = w.sum()
            if mass > 0:
                n = self.particles * max(1, int(min(np.rint(mass), self.max_targets)))
                X, w = self.reference_resample(X, w / mass, n, s.seed, step)
                w = w * mass
        mass = w.sum()
        anchor = s.anchor
        if (kc.max_weight and mass > 0) or mass > kc.extract:
            wn = w / mass
            mean = wn @ X
            d = X - mean
            cov = (d * wn[:, None]).T @ d
            est, cov3 = mean[None, :3], 0.5 * (cov[:3, :3] + cov[:3, :3].T)
            anchor = mean
        else:
            est, cov3 = np.zeros((0, 3)), NAN33
        out = StepOutput(est, cov3, np.nan, False, NAN3)
        return SmcState(X, w, u_eff, anchor, s.seed, step), out

    def reference(self) -> "Reference":
        """This filter stepped by reference_init / reference_step: its `run` is the oracle
        of the kernel's."""
        return Reference(self)


@dataclass(frozen=True)
class Reference(FilterBase):
    """An SmcPhd stepped by its numpy reference (FilterBase.run's loop)."""

    filt: SmcPhd

    def init(self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None):
        return self.filt.reference_init(m0, P0, rng)

    def step(self, s: SmcState, u: np.ndarray | None, Z: np.ndarray):
        return self.filt.reference_step(s, u, Z)
