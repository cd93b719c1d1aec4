"""Scenario: ground truth from a dynamics backend, then the sensor streams and data loss.

config -> (meat, gripper plan, dynamics) -> Truth -> Measurements. Every stage draws from its
own generator so that, for a given (seed, trial), the true trajectory is the same whatever
the filter, sensor noise or loss rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from stbphd_cli.gripper import GripperPlan, build_plan
from stbphd_cli.meat import GRAVITY, MeatCut, build_meat
from stbphd_cli.registry import DROPOUT, DYNAMICS

STREAMS = ("meat", "dynamics", "sensor", "dropout", "filter", "particles")


def trial_rngs(seed: int, trial: int) -> dict[str, np.random.Generator]:
    """One independent generator per stage from SeedSequence([seed, trial])."""
    children = np.random.SeedSequence([int(seed), int(trial)]).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children)}


@dataclass(frozen=True)
class Truth:
    """t (N+1,); cog, vel (N+1, 3); force, torque (N, 3): the claw wrench applied over step
    k -> k+1 (force on the cut, torque about the grasp centre); grip (N+1, 3) grasp centre."""

    meat: MeatCut
    t: np.ndarray
    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    grip: np.ndarray


def simulate(cfg: DictConfig, rngs: dict[str, np.random.Generator]) -> Truth:
    meat = build_meat(cfg.meat, rngs["meat"])
    lift = float(cfg.meat.initial_speed_cm_s) / 100.0
    plan = build_plan(cfg.gripper, meat.grip_centre0, lift, float(cfg.T), float(cfg.tau))
    backend = DYNAMICS.get(cfg.dynamics.name).build(
        cfg.dynamics, meat, plan, float(cfg.tau), rngs["dynamics"])
    return integrate(backend, plan, meat)


def integrate(backend, plan: GripperPlan, meat: MeatCut) -> Truth:
    n = plan.t.size - 1
    s = backend.init(plan)
    cog, vel = np.empty((n + 1, 3)), np.empty((n + 1, 3))
    force, torque = np.empty((n, 3)), np.empty((n, 3))
    cog[0], vel[0] = s.r, s.v
    for k in range(n):
        s = backend.step(s, plan)
        cog[k + 1], vel[k + 1], force[k], torque[k] = s.r, s.v, s.force, s.torque
    return Truth(meat, plan.t, cog, vel, force, torque, plan.p)


@dataclass(frozen=True)
class Measurements:
    """What the estimator sees at steps k = 1..N.

    force (N, 3): F/T force sample over step k-1 -> k (N); torque (N, 3);
    obs (N, Mmax, 3) CoG observations padded with NaN, n_obs (N,) how many are real;
    available (N,) whether the F/T sample of step k arrived (if not, force, torque and the
    observations of that step are lost: NaN and n_obs = 0); detected (N,) whether the true
    CoG produced an observation.
    """

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    n_obs: np.ndarray
    available: np.ndarray
    detected: np.ndarray

    def observations(self, k: int) -> np.ndarray:
        """The observation set of step k+1 (0-based row k): (M, 3)."""
        return self.obs[k, : self.n_obs[k]]


def obs_covariance(sensor: DictConfig) -> np.ndarray:
    """R (3, 3) in m^2 from `obs_var_cm2` (cm^2)."""
    return np.diag(np.asarray(sensor.obs_var_cm2, dtype=float) * 1e-4)


def sense(truth: Truth, cfg: DictConfig, rngs: dict[str, np.random.Generator]) -> Measurements:
    """F/T force = true force + bias + N(0, force_std^2 I); CoG observation z = r_c + N(0, R)
    with probability p_detect (a fraction outlier_rate of them with an extra
    N(0, outlier_std^2 I) gross error), plus Poisson(clutter_rate) false points uniform in the
    workspace; then the dropout mask removes whole steps."""
    sc, rng = cfg.sensor, rngs["sensor"]
    n = truth.force.shape[0]
    bias = rng.normal(0.0, float(sc.force_bias_std), size=3)
    force = truth.force + bias + rng.normal(0.0, float(sc.force_std), size=(n, 3))
    torque = truth.torque + rng.normal(0.0, float(sc.torque_std), size=(n, 3))
    L = np.linalg.cholesky(obs_covariance(sc))
    detected = rng.random(n) < float(sc.p_detect)
    z_true = truth.cog[1:] + rng.normal(size=(n, 3)) @ L.T
    # Gross errors of the CoG observation (e.g. the gripper occluding the cut): heavy tails.
    outlier = rng.random(n) < float(sc.outlier_rate)
    z_true += outlier[:, None] * rng.normal(0.0, float(sc.outlier_std_cm) / 100.0, size=(n, 3))
    n_clutter = rng.poisson(float(sc.clutter_rate), size=n)
    ws = np.asarray(sc.workspace_cm, dtype=float).reshape(3, 2) / 100.0
    n_raw = detected.astype(int) + n_clutter
    obs = np.full((n, max(1, int(n_raw.max()) if n else 1), 3), np.nan)
    # Clutter is drawn for every step before the loss mask, so the loss rate never changes
    # which random numbers the surviving observations get.
    for k in np.flatnonzero(n_raw):
        pts = rng.uniform(ws[:, 0], ws[:, 1], size=(n_clutter[k], 3))
        if detected[k]:
            pts = np.vstack([z_true[k], pts])
        obs[k, : len(pts)] = pts
    available = DROPOUT.get(cfg.dropout.name)(cfg.dropout, n, rngs["dropout"])
    n_obs = np.where(available, n_raw, 0)
    obs[~available] = np.nan
    force[~available] = np.nan
    torque[~available] = np.nan
    return Measurements(force, torque, obs, n_obs.astype(int), available, detected)


def control_input(force: np.ndarray, mass: float) -> np.ndarray:
    """u = F_grasp / M + g (paper Section 3.1), the acceleration the force implies."""
    return force / mass + GRAVITY
