"""A chunk of trials through source, world, filter and metrics: the only way a trial runs (one
trial is a chunk of one). run_chunk(job, trials) -> TrialArrays; run.py scores and writes it.

    open loop:    truth (the bodies along their plans) -> sensors -> filter
    closed loop:  step by step: bodies -> sensors -> filter -> controller -> bodies (closed.py)
    recording:    its stream -> filter (recorded.py)
"""

from __future__ import annotations

import numpy as np

import stbphd_cli.pipeline.filtering as filtering
import stbphd_cli.pipeline.sensing as sensing
from stbphd_cli.pipeline.closed import run_closed
from stbphd_cli.pipeline.job import Job
from stbphd_cli.pipeline.online_mass import online_mass
from stbphd_cli.pipeline.recorded import run_recorded
from stbphd_cli.pipeline.stages import assemble, given_mass, prior
from stbphd_cli.pipeline.truth import simulate
from stbphd_cli.results import TrialArrays


def run_chunk(job: Job, trials) -> TrialArrays:
    """The trials (B,) of the job (module docstring)."""
    trials = np.asarray(trials, dtype=np.int64)
    if not job.simulated:
        return run_recorded(job, trials)
    if job.closed:
        return run_closed(job, trials)
    truth, _ = simulate(job, trials)
    sn = sensing.sensors(job.spec, job.spec.seed, trials, job.s, truth.mass)
    meas = sensing.step_range(
        sn, 0, job.spec.steps, truth.fine.force, truth.acc, truth.torque, truth.target
    )
    fmass = given_mass(job, sn, trials, truth.mass)
    m0 = prior(job, sn, trials, truth.cog[:, 0], truth.vel[:, 0], truth.target[:, 0])
    online = None
    if job.spec.online_mass:
        online = online_mass(job, meas, truth.grip_vel)
        fmass = online[1]
    out, seconds = filtering.run_filter(job, meas, m0, fmass, trials, online)
    zeros = np.zeros((trials.size, job.spec.steps, 2))
    return assemble(job, trials, truth, meas, out, seconds, m0, fmass, zeros, zeros, sn)
