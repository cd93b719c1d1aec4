"""Sanity baselines: single-Gaussian filters with the force as control input.

- `kf`: the Kalman filter (Joseph form), compiled (compiled/kf.py) and batched over
  trials like gm_phd; filterpy's KalmanFilter is its independent oracle in the tests.
- `ukf`: the unscented Kalman filter (Julier & Uhlmann 2004) with filterpy's Merwe scaled
  sigma points and unscented transform, compiled (compiled/ukf.py); filterpy itself is its
  oracle (`reference_step`). The CoG model is linear, so the UKF equals the KF up to
  rounding; it is here because a reader expects it.
- `starting_point` (starting_point.py) shares the state and the missing-data rule.

Data association for these one-target filters: the observation with the smallest
Mahalanobis distance inside a chi-square gate (probability `gate_prob`); none inside means a
missed detection (no update). A lost F/T step holds the last control and adds Q_miss, as in
gm_phd.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.filters import NAN3, ChunkFilter, FilterBase, StepOutput
from stbphd_cli.filters.common import (
    SingleParams,
    gate_field,
    gate_threshold,
    missing_cov,
    nearest_in_gate,
    one_step_inputs,
)
from stbphd_cli.filters.compiled import ChunkOutputs, advance
from stbphd_cli.filters.compiled.kf import KfConstants, kf_advance, kf_state
from stbphd_cli.filters.compiled.ukf import UkfConstants, ukf_advance
from stbphd_cli.filters.gaussian import kf_predict
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.registry import FILTERS


@dataclass
class KfParams(SingleParams):
    name: str = "kf"
    family: str = "Kalman filter with force control input; nearest-neighbour gating"
    gate_prob: float = gate_field(0.999)


@dataclass
class UkfParams(KfParams):
    name: str = "ukf"
    family: str = "Unscented Kalman filter (filterpy sigma points) with force control input"
    alpha: float = param(1e-3, gt=0, le=1)
    beta: float = param(2.0, ge=0, le=10, doc="2: optimal for a Gaussian (Wan & van der Merwe)")
    kappa: float = param(0.0, gt=-6, le=100, doc="n + kappa > 0 for the n = 6 state")


@dataclass(frozen=True)
class GaussState:
    """One Gaussian N(m (6,), P (6, 6)) and the last received control (3,)."""

    m: np.ndarray
    P: np.ndarray
    last_u: np.ndarray


@dataclass(frozen=True)
class SingleGaussian(FilterBase):
    """Shared predict (with control, held over lost steps) and step driver."""

    model: LinearModel
    Q_missing: np.ndarray  # q_miss G G^T
    gate: float
    q_miss: float  # sigma_miss^2

    @classmethod
    def build(cls, p, model: LinearModel):
        q_miss = float(p.missing_accel_std) ** 2
        gate = gate_threshold(p.gate_prob)
        return cls(model, missing_cov(model, p), gate, q_miss, **cls.extra(p, model))

    @staticmethod
    def extra(p, model: LinearModel) -> dict:
        return {}

    def init(
        self, m0: np.ndarray, P0: np.ndarray, rng: np.random.Generator | None = None
    ) -> GaussState:
        return GaussState(m0.copy(), P0.copy(), np.zeros(3))

    def q_for(self, u: np.ndarray | None) -> np.ndarray:
        return self.model.Q if u is not None else self.model.Q + self.Q_missing

    def step(
        self, s: GaussState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[GaussState, StepOutput]:
        u_eff = s.last_u if u is None else u
        m, P = self.predict(s.m, s.P, u_eff, self.q_for(u))
        if u is not None:
            m, P = self.update(m, P, Z)
        return GaussState(m, P, u_eff), StepOutput(m[None, :3], P[:3, :3], np.nan, False, NAN3)

    def predict(self, m, P, u, Q):
        """x' = F x + B u, P' = F P F^T + Q (the shared kernel)."""
        mdl = self.model
        m1, P1 = kf_predict(m[None], P[None], mdl.F, Q, mdl.B @ u)
        return m1[0], P1[0]

    def update(self, m, P, Z):
        """No measurement update (the physics-only prediction); filters override this."""
        return m, P


@dataclass(frozen=True)
class CompiledGaussian(ChunkFilter, SingleGaussian):
    """A single Gaussian whose step, run and run_chunk are the compiled kernel
    (compiled/kf.py): predict with F, B and Q of the shared model, then, if UPDATES, the
    Kalman update with the gated nearest observation."""

    UPDATES: ClassVar[bool] = False
    KERNEL: ClassVar = staticmethod(kf_advance)
    cap: ClassVar[int] = 1

    def constants(self) -> KfConstants:
        return KfConstants(self.model.kinematic, self.model.R, self.gate, self.UPDATES)

    def initial_state(self, m0: np.ndarray, P0: np.ndarray, seeds=None):
        return kf_state(m0, P0)

    def step(self, s: GaussState, u: np.ndarray | None, Z: np.ndarray):
        """One step: the kernel on a one-step stream from the state."""
        st = kf_state(s.m[None], s.P)
        st.last_u[0] = s.last_u
        inp = one_step_inputs(u, Z, s.last_u, self.noise(1))
        out = ChunkOutputs.empty(1, 1, 1)
        advance(self.KERNEL, self.model.tau, st, inp, self.constants(), out)
        m, P = st.m[0], st.P[0]
        return GaussState(m, P, st.last_u[0].copy()), StepOutput(
            m[None, :3], P[:3, :3], np.nan, False, NAN3
        )


@FILTERS.register("kf")
@dataclass(frozen=True)
class Kf(CompiledGaussian):
    Params: ClassVar[type] = KfParams
    UPDATES: ClassVar[bool] = True


@FILTERS.register("ukf")
@dataclass(frozen=True)
class Ukf(CompiledGaussian):
    """The UKF: `step`, `run` and `run_chunk` are the compiled kernel (compiled/ukf.py);
    `reference_step` (filterpy's sigma points and unscented transform, `predict` and
    `update` below) is its test oracle."""

    Params: ClassVar[type] = UkfParams
    UPDATES: ClassVar[bool] = True
    KERNEL: ClassVar = staticmethod(ukf_advance)
    points: object = None  # filterpy.kalman.MerweScaledSigmaPoints

    @staticmethod
    def extra(p, model: LinearModel) -> dict:
        from filterpy.kalman import MerweScaledSigmaPoints

        return {"points": MerweScaledSigmaPoints(6, float(p.alpha), float(p.beta), float(p.kappa))}

    def constants(self) -> UkfConstants:
        """filterpy's weights and the spread n + lambda of its sigma points, as it computes
        them (MerweScaledSigmaPoints.sigma_points)."""
        pts = self.points
        lambda_ = pts.alpha**2 * (pts.n + pts.kappa) - pts.n
        return UkfConstants(
            self.model.kinematic, self.model.R, self.gate, pts.Wm, pts.Wc, float(lambda_ + pts.n)
        )

    def reference_step(
        self, s: GaussState, u: np.ndarray | None, Z: np.ndarray
    ) -> tuple[GaussState, StepOutput]:
        """One step in Python with filterpy (predict, then update if the F/T sample
        arrived): the compiled kernel's test oracle."""
        return SingleGaussian.step(self, s, u, Z)

    def predict(self, m, P, u, Q):
        """Sigma points through x' = F x + B u, then the unscented transform (+ Q)."""
        from filterpy.kalman import unscented_transform

        mdl = self.model
        sig = self.points.sigma_points(m, P) @ mdl.F.T + mdl.B @ u
        m, P = unscented_transform(sig, self.points.Wm, self.points.Wc, Q)
        return m, 0.5 * (P + P.T)

    def update(self, m, P, Z):
        """Unscented update: sigma points through h(x) = H x, cross-covariance, gain;
        covariance P - K S K^T (the UKF's form; equal to Joseph for the optimal gain)."""
        from filterpy.kalman import unscented_transform

        mdl, pts = self.model, self.points
        sig = pts.sigma_points(m, P)
        zs = sig @ mdl.H.T
        z_pred, S = unscented_transform(zs, pts.Wm, pts.Wc, mdl.R)
        z = nearest_in_gate(Z, z_pred, S, self.gate)
        if z is None:
            return m, P
        Pxz = np.einsum("i,ij,ik->jk", pts.Wc, sig - m, zs - z_pred)
        K = Pxz @ np.linalg.inv(S)
        P = P - K @ S @ K.T
        return m + K @ (z - z_pred), 0.5 * (P + P.T)
