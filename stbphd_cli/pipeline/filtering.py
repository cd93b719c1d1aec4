"""The filter stage of a chunk: what each trial's filter is given (its mass, the process noise
it is told, its prior) and the compiled chunk kernel over the measurement streams.

The force noise the filters are told (`filter.force_uncertainty`, docs/method.md §5):
    datasheet:  sigma_F^2 = sigma_n^2 / n + sigma_b^2 + sigma_rel^2 (M g)^2
    none:       sigma_F^2 = sigma_n^2 / n
with sigma_n the F/T noise per raw sample (sensor.force_std), n the samples the driver
averages a step (world.substeps with ft_decimate: mean, else 1), sigma_b the residual bias
(sensor.force_bias_std), and sigma_rel^2 = sigma_gain^2 + sigma_mass^2 the relative
calibration error of F / M: the gain accuracy (world.ft_gain_error; 0 with mass_source: ft,
whose weighing shares the gain) and the accuracy of the mass source (scale: mass_error,
volume: volume_error, ft: the weighing's sqrt(sigma_n^2 / n_w + sigma_b^2) / (M g)). The
process noise is then q = sigma_F^2 / M^2 + sigma_a^2 (filters/model.py); in the ideal
world every term but sigma_n^2 is 0, so both options tell the filter its own model.
"""

from __future__ import annotations

import math

import numpy as np

from stbphd_cli import draws
from stbphd_cli.filters import ChunkFilter, seed_of
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs
from stbphd_cli.pipeline.job import Job
from stbphd_cli.streams import MeasurementBatch, control_input
from stbphd_cli.units import G


def told_force_variance(job: Job, mass: np.ndarray) -> np.ndarray:
    """sigma_F^2 (B,) N^2 the filters are told for the masses they are given (docstring)."""
    spec = job.spec
    w, sc = spec.world, spec.sensor
    n = 1 if w.ft_decimate == "last" else job.s
    var = float(sc.force_std) ** 2 / n
    if getattr(spec.filter, "force_uncertainty", "datasheet") == "none":
        return np.full(mass.shape, var)
    var += float(sc.force_bias_std) ** 2
    gain = 0.0 if w.mass_source == "ft" else float(w.ft_gain_error)
    if w.mass_source == "scale":
        rel_mass = float(w.mass_error)
    elif w.mass_source == "volume":
        rel_mass = float(w.volume_error)
    elif w.mass_source == "ft":
        n_w = max(1, int(round(float(w.weighing_s) / job.dt)))
        weigh = math.sqrt(float(sc.force_std) ** 2 / n_w + float(sc.force_bias_std) ** 2)
        rel_mass = weigh / (mass * G)
    else:
        rel_mass = 0.0
    return var + (gain**2 + np.asarray(rel_mass) ** 2) * (mass * G) ** 2


def process_noise(
    job: Job, filt: ChunkFilter, mass: np.ndarray, extra_var: np.ndarray | None = None
) -> np.ndarray:
    """[q, q_miss] (B, 2) of each trial's filter for the mass it is given (extra_var (B,) N^2
    added to the told force variance: mass=auto's)."""
    model = filt.model
    if model.kinematic:  # the force does not enter the prediction: the same q for every mass
        q = np.full(mass.shape, model.q)
    else:
        sa = float(getattr(job.spec.filter, "accel_std", 0.0))
        var = told_force_variance(job, mass) + (0.0 if extra_var is None else extra_var)
        q = var / mass**2 + sa**2  # filters/model.py: process_intensity
    return np.column_stack([q, np.full(mass.shape, filt.q_miss)])


def filter_seeds(seed: int, trials: np.ndarray) -> np.ndarray:
    """Each trial's filter seed (uint64): a particle filter's key (stream filter.particles)."""
    return draws.bits64(seed, trials, "filter.particles")


def inputs(job: Job, meas: MeasurementBatch, mass: np.ndarray, trials, online=None) -> ChunkInputs:
    """The kernel's inputs: the control u = F / M + g of every step (M the mass each trial's
    filter is given; mass=auto: online = (u, M, extra variance) of online_mass), the flat
    observations, the process noise, the seeds."""
    if online is None:
        u, extra = control_input(meas.force, mass[:, None, None]), None
    else:
        u, mass, extra = online
    return ChunkInputs(
        np.ascontiguousarray(u),
        np.ascontiguousarray(meas.available),
        np.ascontiguousarray(meas.obs),
        meas.off,
        process_noise(job, job.filt, mass, extra),
        filter_seeds(job.spec.seed, np.asarray(trials)),
    )


def run_filter(
    job: Job, meas: MeasurementBatch, m0: np.ndarray, mass: np.ndarray, trials, online=None
) -> tuple[ChunkOutputs, np.ndarray]:
    """The job's filter over the chunk's streams from the priors m0 (B, 6): its outputs and
    each trial's own seconds (B,): the fastest of spec.time_runs runs."""
    inp = inputs(job, meas, mass, trials, online)
    return job.filt.run_chunk(inp, m0, job.P0, slots=4, runs=job.spec.time_runs)


__all__ = ["run_filter", "inputs", "process_noise", "told_force_variance", "seed_of"]
