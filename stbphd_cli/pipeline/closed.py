"""The closed loop of a chunk: bodies -> sensors -> filter -> controller -> gripper tilt ->
bodies, a filter step at a time for all B trials at once, so that the correction changes the
true CoG trajectory and the F/T sensor sees the result. The same stages as the open loop
(sensing.step_range, the filter's compiled kernel, the backend's advance), called a step at a
time: with the `none` controller it is the open loop, number for number (tested)."""

from __future__ import annotations

import numpy as np

import stbphd_cli.pipeline.filtering as filtering
import stbphd_cli.pipeline.sensing as sensing
from stbphd_cli.filters.compiled import ChunkOutputs, advance
from stbphd_cli.pipeline.stages import assemble, given_mass, prior
from stbphd_cli.pipeline.truth import bodies, read_out
from stbphd_cli.results import TrialArrays
from stbphd_cli.streams import MeasurementBatch


def run_closed(job, trials: np.ndarray) -> TrialArrays:
    spec, s = job.spec, job.s
    N, sees = spec.steps, spec.world.camera_sees
    b = bodies(job, trials)
    body, plan, B = b.body, b.plan, trials.size
    fine, extra = body.fine_arrays(sees)
    state = body.start()
    if isinstance(state, tuple):  # arrays of B trials (point mass)
        fine.cog[:, 0], fine.vel[:, 0] = state
        extra["target"][:, :1] = body.target(fine.cog[:, :1], None, sees)
    else:  # per-trial states
        for i, st in enumerate(state):
            body.record(fine, extra, i, 0, st, sees)
    mass = np.array([c.mass for c in b.cuts])
    sn = sensing.sensors(spec, spec.seed, trials, s, mass)
    fmass = given_mass(job, sn, trials, mass)
    m0 = prior(job, sn, trials, fine.cog[:, 0], fine.vel[:, 0], extra["target"][:, 0])
    filt = job.filt
    fst, const, kernel = filt.initial_state(m0, job.P0, None), filt.constants(), type(filt).KERNEL
    tilt, tilt_deg = np.zeros((B, 2)), np.zeros((B, N * s + 1, 2))
    tilts, rates = np.empty((B, N, 2)), np.empty((B, N, 2))
    seconds, steps, outs = np.zeros(B), [], []
    for k in range(N):
        j0, j1 = k * s, (k + 1) * s
        body.advance(state, fine, extra, j0, j1, tilt, sees)
        tilt_deg[:, j0 + 1 : j1 + 1] = np.degrees(tilt)[:, None]
        mk = sensing.step_range(
            sn, k, k + 1, fine.force, plan.a, extra["torque"][:, ::s], extra["target"], tilt_deg
        )
        out = ChunkOutputs.empty(B, 1, int(filt.cap))
        inp = filtering.inputs(job, mk, fmass, trials)
        seconds += advance(kernel, spec.tau, fst, inp, const, out, timed=True)
        # the controller sees the estimate and the gripper's own pose, never the truth
        cmd = job.controller.step_batch(tilt, out.est[:, 0, 0], plan.p[:, j1])
        tilt, tilts[:, k], rates[:, k] = cmd.tilt, cmd.tilt, cmd.rate
        steps.append(mk)
        outs.append(out)
    truth = read_out(job, b, fine, extra["torque"], extra["target"])
    meas = MeasurementBatch.join_steps(steps)
    width = max(1, int(max(o.n_est.max(initial=0) for o in outs)))
    joined = ChunkOutputs(
        *(np.concatenate([getattr(o, f)[:, :, :width] if f == "est" else getattr(o, f)
                          for o in outs], axis=1) for f in ChunkOutputs._fields[:-1]), seconds
    )  # fmt: skip
    return assemble(job, trials, truth, meas, joined, seconds, m0, fmass, tilts, rates, sn)
