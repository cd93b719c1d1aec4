"""One trial as a chunk of one, unpacked for a notebook or a test: its truth, measurements and
filter trace as per-trial arrays (no leading trial axis), and its summary and per-step metrics.

    truth, meas, trace, summary, per_step = run_trial(cfg, 3)
    inp = trial_inputs(cfg, 3)       # the streams a filter sees, its prior, the filter itself
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

import stbphd_cli.pipeline.filtering as filtering
import stbphd_cli.pipeline.sensing as sensing
from stbphd_cli import results
from stbphd_cli.filters import Trace
from stbphd_cli.filters.model import LinearModel
from stbphd_cli.pipeline.chunk import run_chunk
from stbphd_cli.pipeline.job import Job, build_filter, prepare
from stbphd_cli.pipeline.spec import resolve
from stbphd_cli.pipeline.stages import given_mass, prior
from stbphd_cli.pipeline.truth import simulate
from stbphd_cli.streams import Measurements, Truth


class TrialRun(NamedTuple):
    truth: Truth
    meas: Measurements
    trace: Trace
    summary: dict
    per_step: dict


class TrialInputs(NamedTuple):
    """What trial `trial`'s filter receives: the truth, its measurement stream, the filter
    and its model for the mass it is given, its prior N(m0, P0), its control u (N, 3) and
    its seed (the particle filters')."""

    truth: Truth
    meas: Measurements
    filt: Any
    model: LinearModel
    m0: np.ndarray
    P0: np.ndarray
    u: np.ndarray
    seed: int
    job: Job


def _job(cfg) -> Job:
    return cfg if isinstance(cfg, Job) else prepare(resolve(cfg))


def truth_of(a: results.TrialArrays, b: int = 0) -> Truth:
    """Trial b of a chunk's arrays as a per-trial Truth (no fine series)."""
    return Truth(
        a.t[b], a.cog[b], a.vel[b], a.force[b], a.torque[b], a.grip[b], a.grip_vel[b],
        float(a.mass[b]), float(a.volume[b]), a.claws[b],
    )  # fmt: skip


def run_trial(cfg, trial: int) -> TrialRun:
    """Trial `trial` of the job (a chunk of one), scored."""
    job = _job(cfg)
    a = run_chunk(job, np.array([trial]))
    summary, per_step = results.score(a, job.spec.tau, job.spec.metrics, job.spec.grasp)
    kmax = max(1, int(a.n_est[0].max(initial=0)))
    trace = Trace(
        a.est[0, :, :kmax], a.n_est[0], a.est_cov[0], a.kl[0], a.compensated[0], a.ref[0],
        float(a.seconds[0]),
    )  # fmt: skip
    return TrialRun(
        truth_of(a),
        a.meas.trial(0),
        trace,
        {k: v[0].item() for k, v in summary.items()},
        {k: v[0] for k, v in per_step.items()},
    )


def trial_inputs(cfg, trial: int) -> TrialInputs:
    """The open-loop streams and prior of trial `trial` as its filter receives them."""
    job = _job(cfg)
    spec, trials = job.spec, np.array([trial])
    truth, _ = simulate(job, trials)
    sn = sensing.sensors(spec, spec.seed, trials, job.s, truth.mass)
    meas = sensing.step_range(sn, 0, spec.steps, truth.fine.force, truth.acc, truth.torque,
                              truth.target)  # fmt: skip
    mass = given_mass(job, sn, trials, truth.mass)
    m0 = prior(job, sn, trials, truth.cog[:, 0], truth.vel[:, 0], truth.target[:, 0])
    filt, model = build_filter(spec, float(mass[0]))
    inp = filtering.inputs(job, meas, mass, trials)
    t = Truth(
        truth.t, truth.cog[0], truth.vel[0], truth.force[0], truth.torque[0], truth.grip[0],
        truth.grip_vel, float(truth.mass[0]), float(truth.volume[0]), truth.claws[0],
        truth.target[0, :: job.s], truth.fine.force[0], truth.acc[:-1], job.s,
    )  # fmt: skip
    return TrialInputs(
        t, meas.trial(0), filt, model, m0[0], job.P0, inp.u[0], int(inp.seeds[0]), job
    )
