"""`smc_phd`: the sequential Monte Carlo (particle) PHD filter of Vo, Singh & Doucet (IEEE
TAES 41(4), 2005), the family of the paper's DOA-AVS baseline (a particle PHD method; its
reference did not survive in our copy), with the force as control input.

Per step, particles x_i with weights w_i (sum = expected number of targets):
  predict   x_i <- F x_i + B u + w_i,  w_i ~ N(0, Q)       weights p_S w_i
            (+ rho_b re-acquisition particles from N(a, P_b) with total weight w_b while the
            mass is below the extraction threshold, a = last estimate)
  update    w_i <- w_i [ (1 - p_D) + sum_z p_D g(z | x_i) / (kappa + sum_j p_D g(z | x_j) w_j) ]
  resample  systematic, to rho * max(1, round(mass)) particles of weight mass / N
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
    particles: int = param(2000, ge=10, doc="rho, per expected target")
    birth_particles: int = param(200, ge=1)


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
    R_inv: np.ndarray
    log_norm: float
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    particles: int
    birth_particles: int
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
            np.linalg.inv(model.R),
            -0.5 * logdet,
            float(p.p_survival),
            float(p.p_detect),
            clutter_intensity(p),
            float(p.birth_weight),
            int(p.particles),
            int(p.birth_particles),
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
                idx = systematic_resample(w / mass, n, rng.random())
                X, w = X[idx], np.full(n, mass / n)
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
