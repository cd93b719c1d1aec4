"""A recording as the source: its measurement stream (recordings/readers.py, loaded once by the
job) through the filter; every trial of the job runs the same stream (a particle filter's
randomness differs by trial). The truth is the recording's own where it has one (true_*
columns), else NaN, and the grasp is not judged."""

from __future__ import annotations

import numpy as np

import stbphd_cli.pipeline.filtering as filtering
from stbphd_cli.pipeline.online_mass import online_mass
from stbphd_cli.results import TrialArrays
from stbphd_cli.streams import MeasurementBatch
from stbphd_cli.units import GRAVITY


def run_recorded(job, trials: np.ndarray) -> TrialArrays:
    rec, spec = job.recording, job.spec
    B, n = trials.size, rec.t.size
    one = MeasurementBatch.of(rec.meas)
    meas = MeasurementBatch.concat([one] * B)
    nan = np.full((B, n + 1, 3), np.nan)
    cog = nan.copy()
    cog[:, 0] = rec.prior[:3]
    if rec.truth is not None:
        cog[:, 1:] = rec.truth
    t = np.concatenate([[rec.t[0] - float(spec.tau)], rec.t])
    m0 = np.broadcast_to(rec.prior, (B, 6)).copy()
    mass = np.full(B, job.mass)
    online = None
    if spec.online_mass:  # quasi-static: the apparent gravity is g
        online = online_mass(job, meas, None, np.broadcast_to(GRAVITY, meas.force.shape))
        mass = online[1]
    out, seconds = filtering.run_filter(job, meas, m0, mass, trials, online)
    nan_t = np.full((B, n, 2), np.nan)
    return TrialArrays(
        trials,
        np.broadcast_to(t, (B, n + 1)),
        cog,
        nan.copy(),
        nan.copy(),
        nan.copy(),
        np.full((B, n, 3), np.nan),
        np.full((B, n, 3), np.nan),
        mass if spec.online_mass else np.full(B, job.mass),
        np.full(B, job.volume),
        np.full((B, int(spec.meat.claws), 3), np.nan),
        meas,
        out.est,
        out.n_est,
        out.est_cov,
        out.kl,
        out.fired,
        out.refs,
        seconds,
        m0,
        mass,
        np.full(B, np.nan),
        nan_t,
        nan_t,
        False,
    )
