"""The world's observation of a chunk's true trajectories: the F/T stream and the camera's CoG
observations, as the filters receive them (sim/world.py says what each knob is), written once
for the open and the closed loop: `Sensors` holds a chunk's draws and the F/T sensor's state,
`step_range(k0, k1)` produces steps k0 .. k1 - 1 from the truth so far (the open loop calls
it once for every step, the closed loop once a step).

Step k (0-based) runs from t_k = k tau to t_{k+1}; the filter's step k predicts over it with
the force of its F/T samples and updates with the camera frame handed over by t_{k+1}:
- F/T: raw samples j = 0 .. N s - 1 on the truth's fine grid (dt = tau / s): the claw force
  minus the gripper compensation's residual, through the sensor's low-pass, times (1 +
  gain); the driver hands over the mean (or the last) of the samples taken in
  [t_k - L, t_{k+1} - L) (L the latency; before the lift the sensor read its first sample);
  plus the bias, the drift and the white noise of this unit (std sigma / sqrt(s) for the
  mean of s samples, sigma for the last: exact for white noise);
- camera: frames captured at t_f, handed over at t_f + latency; step k takes the latest
  detected frame handed over in (t_k, t_{k+1}], its target (what the camera sees, the
  fine sample nearest t_f) plus this unit's error (Student-t, outliers); no frame, no
  observation;
- clutter: Poisson(clutter_rate) false points per step uniform in the workspace; a lost step
  (the dropout mask) loses its force sample and all its observations.
Every draw comes from its own stream of draws.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from stbphd_cli import draws
from stbphd_cli.jit import on_threads
from stbphd_cli.registry import DROPOUT
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.sensors import obs_covariance
from stbphd_cli.streams import MeasurementBatch
from stbphd_cli.units import GRAVITY, from_cm

_G = GRAVITY


@njit(cache=True, nogil=True)
def _ft_steps(b0, b1, k0, k1, s, L, alpha, last, eps_mg, gain, F, a_p, y, hist, out):
    """The noiseless F/T reading of steps k0 .. k1 - 1 of trials b0 .. b1 - 1: the raw
    samples of the steps (claw force F (B, Nf, 3) minus eps_mg (B,) (a_p - g)) through the
    low-pass y += alpha (x - y) (state y (B, 3); the first sample starts it) times (1 +
    gain (B, 3)) into hist (B, Nf, 3), then each step's window mean or last into out (B, N,
    3)."""
    for b in range(b0, b1):
        for k in range(k0, k1):
            for j in range(k * s, (k + 1) * s):
                for i in range(3):
                    x = F[b, j, i] - eps_mg[b] * (a_p[j, i] - _G[i])
                    if j == 0 or alpha == 1.0:  # no low-pass: the sample itself
                        y[b, i] = x
                    else:
                        y[b, i] = y[b, i] + alpha * (x - y[b, i])
                    hist[b, j, i] = y[b, i] * (1.0 + gain[b, i])
            lo, hi = k * s - L, (k + 1) * s - L
            for i in range(3):
                if last:
                    out[b, k, i] = hist[b, max(hi - 1, 0), i]
                else:
                    acc = 0.0
                    for j in range(lo, hi):
                        acc += hist[b, max(j, 0), i]
                    out[b, k, i] = acc / (hi - lo)


@njit(cache=True, nogil=True)
def _observations(
    k0, k1, ok, frame_step, frame_index, frame_error, target, avail, clutter_off, clutter
):
    """The flat observation sets of steps k0 .. k1 - 1 of B trials: each step's latest
    frame handed over in it and detected (ok (B, F); a later frame overwrites an earlier
    one), its target (B, N s + 1, 3) at the frame's fine sample plus the frame's error,
    then the step's false points (clutter (C, 3), clutter_off (B, N + 1)); a lost step
    (avail (B, K) False) has none. Returns obs (n, 3), offsets (B, K + 1) (step k of trial
    b owns rows offsets[b, k] : offsets[b, k + 1]; trial b + 1 starts where b ends) and
    detected (B, K). Copies and one addition a coordinate: numpy's numbers."""
    B, F = ok.shape
    K = k1 - k0
    frame = np.full((B, K), -1, dtype=np.int64)
    for b in range(B):
        for f in range(F):
            if ok[b, f]:
                frame[b, frame_step[b, f] - k0] = f
    detected = frame >= 0
    offsets = np.empty((B, K + 1), dtype=np.int64)
    n = 0
    for b in range(B):
        for k in range(K):
            offsets[b, k] = n
            if avail[b, k]:
                n += np.int64(detected[b, k]) + clutter_off[b, k0 + k + 1] - clutter_off[b, k0 + k]
        offsets[b, K] = n
    obs = np.empty((n, 3))
    for b in range(B):
        for k in range(K):
            if not avail[b, k]:
                continue
            r = offsets[b, k]
            f = frame[b, k]
            if f >= 0:
                j = frame_index[b, f]
                for i in range(3):
                    obs[r, i] = target[b, j, i] + frame_error[b, f, i]
                r += 1
            for c in range(clutter_off[b, k0 + k], clutter_off[b, k0 + k + 1]):
                for i in range(3):
                    obs[r, i] = clutter[c, i]
                r += 1
    return obs, offsets, detected


@njit(cache=True, nogil=True)
def _camera_bias(frame_step, frame_index, cog, target, out):
    """out[b] = |mean over the frames handed over (frame_step >= 0) of target - cog at the
    frame's fine sample| (B,): the sum over the frames in order, as numpy's sum over that
    axis adds, then the norm as np.linalg.norm adds its three squares."""
    B, F = frame_step.shape
    acc = np.zeros(3)
    for b in range(B):
        used = 0
        for f in range(F):
            j = frame_index[b, f]
            u = 1.0 if frame_step[b, f] >= 0 else 0.0
            for i in range(3):
                d = (target[b, j, i] - cog[b, j, i]) * u
                acc[i] = d if f == 0 else acc[i] + d
            used += frame_step[b, f] >= 0
        m0, m1, m2 = acc[0] / max(used, 1), acc[1] / max(used, 1), acc[2] / max(used, 1)
        out[b] = np.sqrt((m0 * m0 + m1 * m1) + m2 * m2)


@dataclass
class Sensors:
    """A chunk's sensors (B trials of N steps, s fine samples a step): the world's unit
    draws, every noise drawn up front from its stream, the F/T state, and the camera's frame
    schedule. Built by `sensors`; `step_range` produces measurements."""

    B: int
    N: int
    s: int
    tau: float
    units: worlds.UnitDraws
    world: worlds.WorldParams
    # F/T
    L: int
    alpha: float
    last: bool
    eps_mg: np.ndarray  # (B,) the gripper compensation's mass error eps_g m_g
    y: np.ndarray  # (B, 3) the low-pass state
    hist: np.ndarray  # (B, N s, 3) the low-passed raw samples
    clean: np.ndarray  # (B, N, 3) the noiseless reading of each step
    noise: np.ndarray  # (B, N, 3) bias + drift + white noise of each step
    bias: np.ndarray  # (B, 3) this trial's bias
    sigma: np.ndarray  # (B,) this unit's noise per raw sample (N)
    torque_noise: np.ndarray  # (B, N, 3)
    # camera
    frame_step: np.ndarray  # (B, F) the step each frame is handed over in (-1: never)
    frame_index: np.ndarray  # (B, F) the fine sample it was captured at
    frame_time: np.ndarray  # (B, F) s
    frame_error: np.ndarray  # (B, F, 3) its error (Student-t, this unit's level, outliers)
    frame_u: np.ndarray  # (B, F) the uniform that decides its detection
    # per step
    available: np.ndarray  # (B, N)
    clutter: np.ndarray  # (C, 3) the false points flat, step k of trial b owning rows
    clutter_off: np.ndarray  # (B, N + 1)
    R: np.ndarray  # (3, 3) the covariance the filters are told


def sensors(spec, seed: int, trials: np.ndarray, s: int, mass: np.ndarray) -> Sensors:
    """Every draw of the chunk's sensors (streams sensor.*, world.*, dropout)."""
    w, sc, tau, N = spec.world, spec.sensor, float(spec.tau), spec.steps
    trials = np.asarray(trials, dtype=np.int64)
    B = trials.size
    units = worlds.draw_units(w, float(sc.p_detect), seed, trials)
    last = w.ft_decimate == "last"
    sigma = float(sc.force_std) * units.ft_noise  # (B,) this unit's raw-sample noise
    white = (sigma / (1.0 if last else math.sqrt(s)))[:, None, None]
    noise = white * draws.normal(seed, trials, "sensor.force", (N, 3))
    bias = np.zeros((B, 3))
    if sc.force_bias_std > 0:
        bias = float(sc.force_bias_std) * draws.normal(seed, trials, "sensor.bias", 3)
        noise += bias[:, None]
    if w.ft_drift_n_sqrt_s > 0:
        z = draws.normal(seed, trials, "world.ft_drift", (N, 3))
        noise += np.cumsum(w.ft_drift_n_sqrt_s * math.sqrt(tau) * z, axis=1)
    torque = float(sc.torque_std) * draws.normal(seed, trials, "sensor.torque", (N, 3))
    # the camera
    t = worlds.camera_times(w, float(spec.T), tau, units.camera_phase)
    F = t.shape[1]
    arrive = t + float(w.camera_latency_ms) * 1e-3
    step = np.ceil(arrive / tau - 1e-9).astype(np.int64) - 1
    step[(step >= N) | (step < 0)] = -1
    index = np.clip(np.rint(t / (tau / s)).astype(np.int64), 0, N * s)
    L_R = np.linalg.cholesky(obs_covariance(sc))
    err = draws.normal(seed, trials, "sensor.camera", (F, 3)) @ L_R.T
    err *= units.camera_noise[:, None, None]
    if w.camera_dof is not None:
        nu = float(w.camera_dof)
        # z sqrt(nu / chi2_nu) is Student-t; times sqrt((nu - 2) / nu) its covariance is R
        chi2 = 2.0 * draws.gamma(seed, trials, "world.camera_t", nu / 2.0, F)
        err *= np.sqrt((nu - 2.0) / chi2)[:, :, None]
    if sc.outlier_rate > 0:
        gross = draws.uniform(seed, trials, "sensor.outlier", F) < float(sc.outlier_rate)
        sd = from_cm(float(sc.outlier_std_cm))
        err += gross[:, :, None] * sd * draws.normal(seed, trials, "sensor.outlier_error", (F, 3))
    u_det = draws.uniform(seed, trials, "sensor.detect", F)
    # per step: loss and clutter
    dropout = spec.dropout
    avail = DROPOUT.get(dropout.name)(dropout, draws.uniform(seed, trials, "dropout", N))
    clutter, off = _clutter(sc, seed, trials, N)
    g_err = units.gripper_error * float(w.gripper_mass_kg)
    return Sensors(
        B, N, s, tau, units, w,
        worlds.latency_samples(w, tau), worlds.lowpass_alpha(w, tau), last, g_err,
        np.zeros((B, 3)), np.empty((B, N * s, 3)), np.empty((B, N, 3)), noise, bias, sigma,
        torque,
        step, index, t, err, u_det, avail, clutter, off, obs_covariance(sc),
    )  # fmt: skip


def _clutter(sc, seed: int, trials: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Poisson(clutter_rate) false points per step, uniform in the workspace: flat (C, 3)
    with offsets (B, N + 1) into it (point i of a trial from its own counter blocks)."""
    B = trials.size
    if sc.clutter_rate == 0:
        return np.zeros((0, 3)), np.zeros((B, N + 1), dtype=np.int64)
    counts = draws.poisson(seed, trials, "sensor.clutter_count", float(sc.clutter_rate), N)
    per = counts.sum(axis=1)
    u = draws.uniform(seed, trials, "sensor.clutter", (int(per.max(initial=0)), 3))
    ws = from_cm(np.asarray(sc.workspace_cm, dtype=float).reshape(3, 2))
    keep = np.arange(u.shape[1])[None, :] < per[:, None]
    pts = ws[:, 0] + u[keep] * (ws[:, 1] - ws[:, 0])
    starts = np.concatenate([[0], np.cumsum(per)[:-1]])
    off = starts[:, None] + np.concatenate([np.zeros((B, 1), np.int64), np.cumsum(counts, 1)], 1)
    return pts, off


def step_range(
    sn: Sensors,
    k0: int,
    k1: int,
    force_fine: np.ndarray,
    grip_acc: np.ndarray,
    torque: np.ndarray,
    target: np.ndarray,
    tilt_deg: np.ndarray | None = None,
) -> MeasurementBatch:
    """The measurements of steps k0 .. k1 - 1 (a MeasurementBatch of B trials and k1 - k0
    steps) from the truth so far: the claw force on the fine grid force_fine (B, N s, 3),
    the plan's acceleration grip_acc (N s, 3), the claw torque of each step (B, N, 3), what
    the camera sees on the fine grid target (B, N s + 1, 3), and the gripper's tilt at
    each fine sample (B, N s + 1, 2) deg for the occlusion (None: upright)."""
    on_threads(_ft_steps, sn.B, k0, k1, sn.s, sn.L, sn.alpha, sn.last, sn.eps_mg,
               sn.units.gain, force_fine, grip_acc, sn.y, sn.hist, sn.clean)  # fmt: skip
    avail = sn.available[:, k0:k1]
    force = np.where(avail[..., None], sn.clean[:, k0:k1] + sn.noise[:, k0:k1], np.nan)
    tq = np.where(avail[..., None], torque[:, k0:k1] + sn.torque_noise[:, k0:k1], np.nan)
    # the camera: the latest detected frame handed over in each step
    sel = (sn.frame_step >= k0) & (sn.frame_step < k1)
    tilt = None
    if tilt_deg is not None:
        tilt = tilt_deg[np.arange(sn.B)[:, None], sn.frame_index]
    p = worlds.detect_probability(sn.world, sn.units.p_detect, sn.frame_time, tilt)
    ok = sel & (sn.frame_u < p)
    obs, offsets, detected = _observations(
        k0, k1, ok, sn.frame_step, sn.frame_index, sn.frame_error, target,
        np.ascontiguousarray(avail), sn.clutter_off, sn.clutter,
    )  # fmt: skip
    return MeasurementBatch(force, tq, obs, offsets, avail, detected)


def camera_bias(sn: Sensors, cog_fine: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The norm of the mean offset of what the camera sees from the CoG over the frames it
    handed over (B,) m (world_camera_bias_cm; compiled, _camera_bias)."""
    out = np.empty(sn.B)
    _camera_bias(sn.frame_step, sn.frame_index, cog_fine, target, out)
    return out


def first_frame(sn: Sensors, seed: int, trials: np.ndarray, target0: np.ndarray) -> np.ndarray:
    """The camera's frame at grasp, before the lift (B, 3): what it sees plus an error of
    the unit's level (stream sensor.camera_prior): the paper world's prior position."""
    L_R = np.linalg.cholesky(sn.R)
    err = draws.normal(seed, trials, "sensor.camera_prior", 3) @ L_R.T
    return target0 + err * sn.units.camera_noise[:, None]
