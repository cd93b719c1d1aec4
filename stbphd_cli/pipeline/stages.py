"""The stages the open and the closed loop share after the truth: the mass each trial's
filter is given, its prior, and the chunk's TrialArrays (with the world's per-trial draws as
summary columns)."""

from __future__ import annotations

import numpy as np

import stbphd_cli.pipeline.sensing as sensing
from stbphd_cli.filters.compiled import ChunkOutputs
from stbphd_cli.pipeline.job import Job
from stbphd_cli.pipeline.truth import Truth
from stbphd_cli.results import TrialArrays
from stbphd_cli.sim import world as worlds
from stbphd_cli.streams import MeasurementBatch
from stbphd_cli.units import to_cm


def given_mass(job: Job, sn: sensing.Sensors, trials, mass: np.ndarray) -> np.ndarray:
    """The mass (B,) each trial's filter is given (sim/world.py: mass_source); the F/T
    weighing reads this unit's gain, bias and noise."""
    w = job.spec.world
    n_w = max(1, int(round(float(w.weighing_s) / job.dt)))
    gain_z, bias_z = sn.units.gain[:, 2], sn.bias[:, 2]
    return worlds.given_mass(
        w, float(job.mass), job.spec.seed, trials, gain_z, bias_z, sn.sigma / np.sqrt(n_w)
    )


def prior(job: Job, sn: sensing.Sensors, trials, cog0, vel0, target0) -> np.ndarray:
    """The filters' prior means (B, 6): the true state plus a draw from P0 (prior_source:
    truth, the ideal world: the prior is as good as it says), or the camera's first frame
    with the gripper's initial velocity (prior_source: camera: nothing from the truth)."""
    from stbphd_cli import draws

    spec = job.spec
    if spec.world.prior_source == "camera":
        pos = sensing.first_frame(sn, spec.seed, trials, target0)
        return np.concatenate([pos, np.broadcast_to(job.v0, pos.shape)], axis=1)
    L0 = np.linalg.cholesky(job.P0)
    z = draws.normal(spec.seed, trials, "filter.prior", 6)
    return np.concatenate([cog0, vel0], axis=1) + z @ L0.T


def assemble(
    job: Job,
    trials: np.ndarray,
    truth: Truth,
    meas: MeasurementBatch,
    out: ChunkOutputs,
    seconds: np.ndarray,
    m0: np.ndarray,
    fmass: np.ndarray,
    tilts: np.ndarray,
    rates: np.ndarray,
    sn: sensing.Sensors,
) -> TrialArrays:
    """The chunk's TrialArrays, with the world's per-trial draws as summary columns."""
    B, n = trials.size, job.spec.steps
    columns = {
        "world_ft_gain_x": sn.units.gain[:, 0],
        "world_ft_gain_y": sn.units.gain[:, 1],
        "world_ft_gain_z": sn.units.gain[:, 2],
        "world_mass_error": fmass / truth.mass - 1.0,
        "world_ft_noise_n": sn.sigma,
        "world_camera_noise": sn.units.camera_noise,
        "world_p_detect": sn.units.p_detect,
        "world_camera_bias_cm": to_cm(sensing.camera_bias(sn, truth.fine.cog, truth.target)),
    }
    return TrialArrays(
        trials,
        np.broadcast_to(truth.t, (B, n + 1)),
        truth.cog,
        truth.vel,
        truth.grip,
        np.broadcast_to(truth.grip_vel, (B, n + 1, 3)),
        truth.force,
        truth.torque,
        truth.mass,
        truth.volume,
        truth.claws,
        meas,
        out.est,
        out.n_est,
        out.est_cov,
        out.kl,
        out.fired,
        out.refs,
        seconds,
        m0,
        fmass,
        truth.cog_seconds,
        tilts,
        rates,
        True,
        columns,
    )
