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
    k -> k+1 (force on the cut, torque about the grasp centre); grip, grip_vel (N+1, 3) the
    grasp centre's position and velocity."""

    meat: MeatCut
    t: np.ndarray
    cog: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    grip: np.ndarray
    grip_vel: np.ndarray


def setup(cfg: DictConfig, rngs: dict[str, np.random.Generator]) -> tuple[MeatCut, GripperPlan, object]:
    """The trial's meat cut, gripper plan and dynamics backend."""
    meat = build_meat(cfg.meat, rngs["meat"])
    lift = float(cfg.meat.initial_speed_cm_s) / 100.0
    plan = build_plan(cfg.gripper, meat.grip_centre0, lift, float(cfg.T), float(cfg.tau))
    backend = DYNAMICS.get(cfg.dynamics.name).build(
        cfg.dynamics, meat, plan, float(cfg.tau), rngs["dynamics"])
    return meat, plan, backend


def simulate(cfg: DictConfig, rngs: dict[str, np.random.Generator]) -> Truth:
    """The open-loop true trajectory (the gripper follows its plan)."""
    meat, plan, backend = setup(cfg, rngs)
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
    return Truth(meat, plan.t, cog, vel, force, torque, plan.p, plan.v)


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


@dataclass(frozen=True)
class SensorNoise:
    """Everything random about the sensors of one trial, drawn up front so that the
    open-loop pipeline and the closed loop (controller.py) see the same numbers:
    force (N, 3) bias + white noise; torque (N, 3); obs (N, 3) observation error (with
    outliers); detected (N,); clutter (N, C, 3) NaN-padded false points; available (N,)."""

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    detected: np.ndarray
    clutter: np.ndarray
    available: np.ndarray

    def step(self, k: int) -> "SensorNoise":
        return SensorNoise(*(a[k : k + 1] for a in (self.force, self.torque, self.obs, self.detected,
                                                     self.clutter, self.available)))


def draw_noise(cfg: DictConfig, n: int, rngs: dict[str, np.random.Generator]) -> SensorNoise:
    """F/T force noise = bias + N(0, force_std^2 I); CoG observation error N(0, R), a fraction
    outlier_rate of it with an extra N(0, outlier_std^2 I) gross error (e.g. the gripper
    occluding the cut); detection with p_detect; Poisson(clutter_rate) false points uniform
    in the workspace; the dropout mask."""
    sc, rng = cfg.sensor, rngs["sensor"]
    bias = rng.normal(0.0, float(sc.force_bias_std), size=3)
    force = bias + rng.normal(0.0, float(sc.force_std), size=(n, 3))
    torque = rng.normal(0.0, float(sc.torque_std), size=(n, 3))
    L = np.linalg.cholesky(obs_covariance(sc))
    detected = rng.random(n) < float(sc.p_detect)
    obs = rng.normal(size=(n, 3)) @ L.T
    outlier = rng.random(n) < float(sc.outlier_rate)
    obs += outlier[:, None] * rng.normal(0.0, float(sc.outlier_std_cm) / 100.0, size=(n, 3))
    n_clutter = rng.poisson(float(sc.clutter_rate), size=n)
    ws = np.asarray(sc.workspace_cm, dtype=float).reshape(3, 2) / 100.0
    clutter = np.full((n, max(1, int(n_clutter.max()) if n else 1), 3), np.nan)
    # Clutter is drawn for every step before the loss mask, so the loss rate never changes
    # which random numbers the surviving observations get.
    for k in np.flatnonzero(detected.astype(int) + n_clutter):
        clutter[k, : n_clutter[k]] = rng.uniform(ws[:, 0], ws[:, 1], size=(n_clutter[k], 3))
    available = DROPOUT.get(cfg.dropout.name)(cfg.dropout, n, rngs["dropout"])
    return SensorNoise(force, torque, obs, detected, clutter, available)


def measure(cog_next: np.ndarray, force: np.ndarray, torque: np.ndarray, noise: SensorNoise) -> Measurements:
    """The sensor streams of steps whose true CoG at the step's end is cog_next (N, 3) and
    true claw wrench force, torque (N, 3); a lost step loses all of them."""
    n = cog_next.shape[0]
    n_clutter = np.isfinite(noise.clutter[:, :, 0]).sum(axis=1)
    n_raw = noise.detected.astype(int) + n_clutter
    obs = np.full((n, max(1, int(n_raw.max()) if n else 1), 3), np.nan)
    for k in np.flatnonzero(n_raw):
        pts = noise.clutter[k, : n_clutter[k]]
        if noise.detected[k]:
            pts = np.vstack([cog_next[k] + noise.obs[k], pts])
        obs[k, : len(pts)] = pts
    avail = noise.available
    obs[~avail] = np.nan
    F = np.where(avail[:, None], force + noise.force, np.nan)
    T = np.where(avail[:, None], torque + noise.torque, np.nan)
    return Measurements(F, T, obs, np.where(avail, n_raw, 0).astype(int), avail, noise.detected)


def sense(truth: Truth, cfg: DictConfig, rngs: dict[str, np.random.Generator]) -> Measurements:
    """The open-loop sensor streams of a simulated trajectory (draw_noise, then measure)."""
    noise = draw_noise(cfg, truth.force.shape[0], rngs)
    return measure(truth.cog[1:], truth.force, truth.torque, noise)


def control_input(force: np.ndarray, mass: float) -> np.ndarray:
    """u = F_grasp / M + g (paper Section 3.1), the acceleration the force implies."""
    return force / mass + GRAVITY
