"""`smc_phd`: the sequential Monte Carlo (particle) PHD filter of Vo, Singh & Doucet (IEEE
TAES 41(4), 2005), the family of the paper's DOA-AVS baseline (a particle PHD method; its
reference did not survive in our copy), with the force as control input.

Per step, particles x_i with weights w_i (sum = expected number of targets):
  predict   x_i <- F x_i + B u + w_i,  w_i ~ N(0, Q)       weights p_S w_i
            (+ rho_b re-acquisition particles with total weight w_b while the mass is below
            the extraction threshold: around this step's observations, N([z, v_a], diag(R,
            P_b,vel)) (measurement-driven birth, Ristic, Clark & Vo 2010), or from N(a, P_b)
            when the step has none, a = last estimate)
  update    w_i <- w_i [ (1 - p_D) + sum_z p_D g(z | x_i) / (kappa + sum_j p_D g(z | x_j) w_j) ]
  resample  systematic, to rho * max(1, round(mass)) particles of weight mass / N, or
            Gaussian re-seeding when the effective sample size is below reseed_ess of them
            (SmcPhd.resample: how an outage is recovered from)
  estimate  the weighted mean and covariance, if the mass exceeds the extraction threshold
Randomness: a generator per step from SeedSequence([seed, step]), the seed drawn from the
trial's filter stream, so the state stays a pure value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, NAN33, FilterBase, StepOutput
from stbphd_cli.filters.common import (
    RfsParams,
    birth_cov,
    clutter_intensity,
    missing_cov,
    needs_birth,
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


@dataclass(frozen=True)
class SmcState:
    """Particles X (N, 6), weights w (N,), last control (3,), anchor (6,), seed and step."""

    X: np.ndarray
    w: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    seed: int
    k: int


def psd_sqrt(A: np.ndarray) -> np.ndarray:
    """L with L L^T = A for a symmetric PSD (possibly singular) A."""
    vals, vecs = np.linalg.eigh(0.5 * (A + A.T))
    return vecs * np.sqrt(np.maximum(vals, 0.0))


def systematic_resample(w: np.ndarray, n: int, u0: float) -> np.ndarray:
    """Indices of n systematic draws from normalised weights w, offset u0 in [0, 1)."""
    c = np.cumsum(w)
    c[-1] = 1.0
    return np.searchsorted(c, (u0 + np.arange(n)) / n)


@FILTERS.register("smc_phd")
@dataclass(frozen=True)
class SmcPhd(FilterBase):
    Params: ClassVar[type] = SmcPhdParams

    model: LinearModel
    L_q: np.ndarray
    L_miss: np.ndarray
    L_birth: np.ndarray
    L_zbirth: np.ndarray  # birth around an observation: position R, velocity the birth spread
    R_inv: np.ndarray
    log_norm: float
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    particles: int
    birth_particles: int
    reseed_ess: float
    extract_threshold: float

    @classmethod
    def build(cls, p, model: LinearModel) -> "SmcPhd":
        Q_miss = missing_cov(model, p)
        _, logdet = np.linalg.slogdet(2 * np.pi * model.R)
        return cls(
            model,
            psd_sqrt(model.Q),
            psd_sqrt(model.Q + Q_miss),
            psd_sqrt(birth_cov(p)),
            psd_sqrt(
                np.block([[model.R, np.zeros((3, 3))], [np.zeros((3, 3)), birth_cov(p)[3:, 3:]]])
            ),
            np.linalg.inv(model.R),
            -0.5 * logdet,
            float(p.p_survival),
            float(p.p_detect),
            clutter_intensity(p),
            float(p.birth_weight),
            int(p.particles),
            int(p.birth_particles),
            float(p.reseed_ess),
            float(p.extract_threshold),
        )

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> SmcState:
        seed = int((rng or np.random.default_rng(0)).integers(2**63))
        r = np.random.default_rng([seed, 0])
        X = m0 + r.standard_normal((self.particles, 6)) @ psd_sqrt(P0).T
        return SmcState(
            X, np.full(self.particles, 1.0 / self.particles), np.zeros(3), m0.copy(), seed, 0
        )

    def resample(self, X: np.ndarray, wn: np.ndarray, n: int, rng: np.random.Generator):
        """n equally weighted particles (weights 1 / n) from X (N, 6) with normalised
        weights wn: systematic resampling, or, when the effective sample size 1 / sum wn^2
        is below reseed_ess of n (after an outage the few particles near the data carry all
        the weight), Gaussian re-seeding from N(mean, cov) of the weighted cloud (Kotecha &
        Djuric 2003): the posterior's two moments kept, its diversity restored. Fewer than 7
        distinct particles left by resampling are roughened by one step of process noise
        (Gordon, Salmond & Smith 1993), so the cloud never collapses to a point."""
        u0 = rng.random()
        if 1.0 / np.sum(wn**2) < self.reseed_ess * n:
            mean = wn @ X
            d = X - mean
            return mean + rng.standard_normal((n, 6)) @ psd_sqrt(
                (d * wn[:, None]).T @ d
            ).T, np.full(n, 1.0 / n)
        idx = systematic_resample(wn, n, u0)
        X = X[idx]
        if np.unique(idx).size <= X.shape[1]:
            X = X + rng.standard_normal(X.shape) @ self.L_q.T
        return X, np.full(n, 1.0 / n)

    def step(self, s: SmcState, u: np.ndarray | None, Z: np.ndarray) -> tuple[SmcState, StepOutput]:
        mdl = self.model
        rng = np.random.default_rng([s.seed, s.k + 1])
        u_eff = s.last_u if u is None else u
        L = self.L_q if u is not None else self.L_miss
        X = s.X @ mdl.F.T + mdl.B @ u_eff + rng.standard_normal(s.X.shape) @ L.T
        w = self.p_survival * s.w
        mass = w.sum()
        if needs_birth(self.birth_weight, mass, self.extract_threshold):
            nb = self.birth_particles
            if u is not None and Z.shape[0]:
                # Measurement-driven birth (Ristic, Clark & Vo 2010): around this step's
                # observations, so a track lost far from the cut is found again.
                centres = np.hstack([Z, np.broadcast_to(s.anchor[3:], (Z.shape[0], 3))])
                Xb = (
                    centres[np.arange(nb) % Z.shape[0]]
                    + rng.standard_normal((nb, 6)) @ self.L_zbirth.T
                )
            else:
                Xb = s.anchor + rng.standard_normal((nb, 6)) @ self.L_birth.T
            X, w = np.vstack([X, Xb]), np.concatenate([w, np.full(nb, self.birth_weight / nb)])
        if u is not None:
            factor = np.full(w.size, 1.0 - self.p_detect)
            if Z.shape[0]:
                y = Z[:, None, :] - (X @ mdl.H.T)[None]  # (M, N, 3)
                g = np.exp(self.log_norm - 0.5 * np.einsum("mnd,de,mne->mn", y, self.R_inv, y))
                den = self.kappa + self.p_detect * (g @ w)  # (M,)
                factor += self.p_detect * np.divide(
                    g, den[:, None], out=np.zeros_like(g), where=den[:, None] > 0
                ).sum(axis=0)
            w = w * factor
            mass = w.sum()
            if mass > 0:
                n = self.particles * max(1, int(round(mass)))
                X, w = self.resample(X, w / mass, n, rng)
                w = w * mass
        mass = w.sum()
        anchor = s.anchor
        if mass > self.extract_threshold:
            wn = w / mass
            mean = wn @ X
            d = X - mean
            cov = (d * wn[:, None]).T @ d
            est, cov3 = mean[None, :3], 0.5 * (cov[:3, :3] + cov[:3, :3].T)
            anchor = mean
        else:
            est, cov3 = np.zeros((0, 3)), NAN33
        return SmcState(X, w, u_eff, anchor, s.seed, s.k + 1), StepOutput(
            est, cov3, np.nan, False, NAN3
        )
