"""The sensors of a simulated grasp: the F/T sensor and the CoG observation, their noise,
detection, clutter and the data-loss mask, turning a true trajectory into the measurement
stream (streams.Measurements) a filter sees. Docs: docs/method.md §4."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.registry import DROPOUT
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.world import WorldDraws, WorldParams
from stbphd_cli.streams import Measurements, Truth
from stbphd_cli.units import from_cm, from_cm2


@dataclass
class SensorParams:
    """Force/torque sensor and CoG observation, both sampled every tau (paper Table 2)."""

    name: str = "ft_camera"
    force_std: float = param(0.2, ge=0, unit="N", doc="white noise per axis on the F/T force")
    force_bias_std: float = param(0.0, ge=0, unit="N", doc="per-trial constant bias per axis")
    torque_std: float = param(0.01, ge=0, unit="N m", doc="white noise per axis on the F/T torque")
    obs_var_cm2: List[float] = param(
        [3.0, 3.0, 1.0], gt=0, length=3, allowed="3 variances > 0", unit="cm^2", doc="R diagonal"
    )
    outlier_rate: float = param(
        0.0, ge=0, le=1, doc="fraction of CoG observations with a gross error"
    )
    outlier_std_cm: float = param(5.0, ge=0, unit="cm", doc="std of that gross error per axis")
    p_detect: float = param(0.98, gt=0, le=1, doc="probability a CoG observation is produced")
    clutter_rate: float = param(
        0.0, ge=0, doc="mean Poisson number of false CoG observations per step"
    )
    workspace_cm: List[float] = param(
        [0.0, 50.0, 0.0, 50.0, 0.0, 50.0],
        length=6,
        unit="cm",
        rule=lambda v: all(v[2 * i] < v[2 * i + 1] for i in range(3)),
        allowed="[x0, x1, y0, y1, z0, z1] with x0 < x1 etc.",
    )


def obs_covariance(sensor: SensorParams) -> np.ndarray:
    """R (3, 3) in m^2 from `obs_var_cm2` (cm^2)."""
    return np.diag(from_cm2(sensor.obs_var_cm2))


@dataclass(frozen=True)
class SensorNoise:
    """Everything random about the sensors of one trial, drawn up front so that the
    open-loop pipeline and the closed loop (closed_loop.py) see the same numbers:
    force (N, 3) bias + drift + white noise; torque (N, 3); obs (N, 3) observation error
    (Student-t in a heavy-tailed world, with outliers); u_detect (N,) the uniform draw that
    decides detection (detected where u_detect < p_detect of the step); clutter (N, C, 3)
    NaN-padded false points; available (N,)."""

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    u_detect: np.ndarray
    clutter: np.ndarray
    available: np.ndarray

    def step(self, k: int) -> "SensorNoise":
        parts = (self.force, self.torque, self.obs, self.u_detect, self.clutter, self.available)
        return SensorNoise(*(a[k : k + 1] for a in parts))


def draw_noise(
    sc: SensorParams,
    dropout: DropoutParams,
    n: int,
    rngs: dict[str, np.random.Generator],
    draws: WorldDraws | None = None,
) -> SensorNoise:
    """F/T force noise = bias + N(0, force_std^2 I) (+ the world's drift, the cumulated
    random walk of `draws`); CoG observation error N(0, R) (times the world's Student-t
    scale factors), a fraction outlier_rate of it with an extra N(0, outlier_std^2 I) gross
    error (e.g. the gripper occluding the cut); the detection draw; Poisson(clutter_rate)
    false points uniform in the workspace; the dropout mask."""
    rng = rngs["sensor"]
    bias = rng.normal(0.0, float(sc.force_bias_std), size=3)
    force = bias + rng.normal(0.0, float(sc.force_std), size=(n, 3))
    if draws is not None and draws.drift.any():
        force = force + np.cumsum(draws.drift, axis=0)
    torque = rng.normal(0.0, float(sc.torque_std), size=(n, 3))
    L = np.linalg.cholesky(obs_covariance(sc))
    u_detect = rng.random(n)
    obs = rng.normal(size=(n, 3)) @ L.T
    if draws is not None:
        obs = obs * draws.t_scale[:, None]
    outlier = rng.random(n) < float(sc.outlier_rate)
    obs += outlier[:, None] * rng.normal(0.0, from_cm(float(sc.outlier_std_cm)), size=(n, 3))
    n_clutter = rng.poisson(float(sc.clutter_rate), size=n)
    ws = from_cm(np.asarray(sc.workspace_cm, dtype=float).reshape(3, 2))
    clutter = np.full((n, max(1, int(n_clutter.max()) if n else 1), 3), np.nan)
    # Clutter is drawn for every step before the loss mask, so the loss rate never changes
    # which random numbers the surviving observations get.
    for k in np.flatnonzero(n_clutter):
        clutter[k, : n_clutter[k]] = rng.uniform(ws[:, 0], ws[:, 1], size=(n_clutter[k], 3))
    available = DROPOUT.get(dropout.name)(dropout, n, rngs["dropout"])
    return SensorNoise(force, torque, obs, u_detect, clutter, available)


def measure(
    target: np.ndarray, force: np.ndarray, torque: np.ndarray, noise: SensorNoise, p_detect
) -> Measurements:
    """The sensor streams of N steps: the camera observes `target` (N, 3) (the true CoG at
    the step's end, or what the world makes of it), the F/T sensor the wrench force, torque
    (N, 3); p_detect is the detection probability (a number, or (N,) per step); a lost step
    loses all of them."""
    n = target.shape[0]
    detected = noise.u_detect < p_detect
    n_clutter = np.isfinite(noise.clutter[:, :, 0]).sum(axis=1)
    n_raw = detected.astype(int) + n_clutter
    obs = np.full((n, max(1, int(n_raw.max()) if n else 1), 3), np.nan)
    for k in np.flatnonzero(n_raw):
        pts = noise.clutter[k, : n_clutter[k]]
        if detected[k]:
            pts = np.vstack([target[k] + noise.obs[k], pts])
        obs[k, : len(pts)] = pts
    avail = noise.available
    obs[~avail] = np.nan
    F = np.where(avail[:, None], force + noise.force, np.nan)
    T = np.where(avail[:, None], torque + noise.torque, np.nan)
    return Measurements(F, T, obs, np.where(avail, n_raw, 0).astype(int), avail, detected)


def sense(
    truth: Truth,
    sensor: SensorParams,
    dropout: DropoutParams,
    rngs: dict[str, np.random.Generator],
    world: WorldParams | None = None,
    draws: WorldDraws | None = None,
    tau: float | None = None,
) -> Measurements:
    """The open-loop sensor streams of a simulated trajectory (draw_noise, then measure); in
    a world that is not ideal, through its F/T chain and camera (sim/world.py)."""
    n = truth.force.shape[0]
    if world is None or worlds.is_ideal(world):
        noise = draw_noise(sensor, dropout, n, rngs)
        return measure(truth.cog[1:], truth.force, truth.torque, noise, float(sensor.p_detect))
    noise = draw_noise(sensor, dropout, n, rngs, draws)
    target = worlds.camera_target(world, truth.cog[1:], truth.centroid[1:])
    F = worlds.ft_signal(world, draws, truth.force_fine, truth.grip_acc_fine, float(tau))
    p = worlds.detect_probability(world, float(sensor.p_detect), truth.t[1:], None)
    return measure(target, F, truth.torque, noise, p)
