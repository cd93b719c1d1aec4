"""The sensors of a simulated grasp: the F/T sensor and the CoG observation, their noise,
detection, clutter and the data-loss mask, turning a true trajectory into the measurement
stream (streams.Measurements) a filter sees. Docs: docs/method.md §4."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import List

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.registry import DROPOUT
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.dropout import DropoutParams
from stbphd_cli.sim.world import WorldDraws, WorldParams
from stbphd_cli.streams import MeasurementBatch, Measurements, Truth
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
        0.0, ge=0, le=1000, doc="mean Poisson number of false CoG observations per step"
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


@functools.lru_cache(maxsize=64)
def _obs_factor(obs_var_cm2: tuple[float, ...]) -> np.ndarray:
    """The Cholesky factor of R (the same for every trial of a job: computed once)."""
    L = np.linalg.cholesky(np.diag(from_cm2(list(obs_var_cm2))))
    L.flags.writeable = False
    return L


@dataclass(frozen=True)
class SensorNoise:
    """Everything random about the sensors of one trial (or, stacked, of B trials: a
    leading trial axis on every array but `clutter`), drawn up front so that the open-loop
    pipeline and the closed loop (closed_loop.py) see the same numbers: force (N, 3) bias +
    drift + white noise; torque (N, 3); obs (N, 3) observation error (Student-t in a
    heavy-tailed world, with outliers); u_detect (N,) the uniform draw that decides
    detection (detected where u_detect < p_detect of the step); the false points flat,
    clutter (C, 3), step k owning rows clutter_off[k] : clutter_off[k + 1] (clutter_off
    (N + 1,)); available (N,)."""

    force: np.ndarray
    torque: np.ndarray
    obs: np.ndarray
    u_detect: np.ndarray
    clutter: np.ndarray
    clutter_off: np.ndarray
    available: np.ndarray

    def step(self, k: int) -> "SensorNoise":
        """Step k of one trial's noise as a one-step SensorNoise."""
        a, b = self.clutter_off[k], self.clutter_off[k + 1]
        parts = (self.force, self.torque, self.obs, self.u_detect)
        return SensorNoise(
            *(x[k : k + 1] for x in parts),
            self.clutter[a:b],
            np.array([0, b - a]),
            self.available[k : k + 1],
        )


def stack_noise(noises: list[SensorNoise]) -> SensorNoise:
    """B trials' noise with a leading trial axis; the clutter stays flat, clutter_off
    (B, N + 1) indexing the stacked points."""
    sizes = np.array([n.clutter.shape[0] for n in noises], dtype=np.int64)
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return SensorNoise(
        np.stack([n.force for n in noises]),
        np.stack([n.torque for n in noises]),
        np.stack([n.obs for n in noises]),
        np.stack([n.u_detect for n in noises]),
        np.concatenate([n.clutter for n in noises]) if noises else np.zeros((0, 3)),
        np.stack([n.clutter_off for n in noises]) + base[:, None],
        np.stack([n.available for n in noises]),
    )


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
    L = _obs_factor(tuple(float(v) for v in sc.obs_var_cm2))
    u_detect = rng.random(n)
    obs = rng.normal(size=(n, 3)) @ L.T
    if draws is not None:
        obs = obs * draws.t_scale[:, None]
    outlier = rng.random(n) < float(sc.outlier_rate)
    obs += outlier[:, None] * rng.normal(0.0, from_cm(float(sc.outlier_std_cm)), size=(n, 3))
    n_clutter = rng.poisson(float(sc.clutter_rate), size=n)
    ws = from_cm(np.asarray(sc.workspace_cm, dtype=float).reshape(3, 2))
    # Clutter is drawn for every step before the loss mask, so the loss rate never changes
    # which random numbers the surviving observations get; step after step, in one call
    # (the same numbers as one call per step).
    clutter = rng.uniform(ws[:, 0], ws[:, 1], size=(int(n_clutter.sum()), 3))
    off = np.concatenate([[0], np.cumsum(n_clutter)]).astype(np.int64)
    available = DROPOUT.get(dropout.name)(dropout, n, rngs["dropout"])
    return SensorNoise(force, torque, obs, u_detect, clutter, off, available)


def measure_batch(
    target: np.ndarray, force: np.ndarray, torque: np.ndarray, noise: SensorNoise, p_detect
) -> MeasurementBatch:
    """The sensor streams of B trials of N steps: the camera observes `target` (B, N, 3)
    (the true CoG at the step's end, or what the world makes of it), the F/T sensor the
    wrench force, torque (B, N, 3); `noise` stacked (stack_noise); p_detect the detection
    probability (a number, or (B, N) per step). A step's observations are the true one (if
    detected) then its false points; a lost step loses all of them."""
    detected = noise.u_detect < p_detect
    avail = noise.available
    n_clutter = np.diff(noise.clutter_off, axis=1)
    n_obs = np.where(avail, detected.astype(np.int64) + n_clutter, 0)
    off = np.concatenate([[0], np.cumsum(n_obs.ravel())]).astype(np.int64)
    starts = off[:-1].reshape(n_obs.shape)
    obs = np.empty((int(off[-1]), 3))
    true_rows = avail & detected
    obs[starts[true_rows]] = target[true_rows] + noise.obs[true_rows]
    # the false points of the steps that arrived, after the step's true observation
    keep = np.repeat(avail.ravel(), n_clutter.ravel())
    first = np.repeat((starts + true_rows).ravel(), n_clutter.ravel())
    rank = np.arange(noise.clutter.shape[0]) - np.repeat(
        noise.clutter_off[:, :-1].ravel(), n_clutter.ravel()
    )
    obs[(first + rank)[keep]] = noise.clutter[keep]
    F = np.where(avail[..., None], force + noise.force, np.nan)
    T = np.where(avail[..., None], torque + noise.torque, np.nan)
    B = n_obs.shape[0]
    offsets = np.concatenate([starts, off[1:].reshape(n_obs.shape)[:, -1:]], axis=1)
    return MeasurementBatch(F, T, obs, offsets.reshape(B, -1), avail, detected)


def measure(
    target: np.ndarray, force: np.ndarray, torque: np.ndarray, noise: SensorNoise, p_detect
) -> Measurements:
    """measure_batch of one trial of N steps (target, force, torque (N, 3); p_detect a
    number or (N,)), as padded Measurements."""
    p = p_detect if np.ndim(p_detect) == 0 else np.asarray(p_detect)[None]
    one = SensorNoise(
        noise.force[None],
        noise.torque[None],
        noise.obs[None],
        noise.u_detect[None],
        noise.clutter,
        noise.clutter_off[None],
        noise.available[None],
    )
    return measure_batch(target[None], force[None], torque[None], one, p).trial(0)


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
