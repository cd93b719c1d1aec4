"""The batched engine: a job's trials in chunks, every stage over arrays of trials at once.

For the open-loop point-mass simulator and a filter with a compiled batch path (run_batch:
stb_phd, gm_phd, kf, starting_point) a chunk of trials runs as
    per trial, in Python: the trial's generators (sim/seeding.py), the cut's density field
        and claw angles, the disturbance, the sensor noise and loss, the world's draws and
        F/T chain, the prior -- every random number drawn by the very calls the per-trial
        path makes, from the same generators;
    per chunk, compiled or vectorised: the claws (bisection), the plans, the point-mass
        integration, the measurement streams (flat observation sets), the filter
        (kernels.py on threads), the metrics and the grasp outcome (results.score).
Each trial's numbers are those of the per-trial path (trial.py) bit for bit, whatever the
chunk (tests/test_engine.py). `supports` says which jobs the engine takes; the others run
trial by trial.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from stbphd_cli.dynamics.point_mass import (
    compliance,
    disturbance_series,
    draw_disturbance,
    integrate_batch,
    step_times,
)
from stbphd_cli.filters import ChunkFilter, StreamOutput
from stbphd_cli.filters.common import prior_cov
from stbphd_cli.filters.compiled import ChunkInputs
from stbphd_cli.filters.model import process_intensity
from stbphd_cli.results import TrialArrays
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.gripper import place_plan, plan_profile
from stbphd_cli.sim.meat import (
    assemble_cut,
    box_claw_points,
    cut_geometry,
    cut_offset,
    draw_field_and_angles,
    mass_and_volume,
    relative_batch,
)
from stbphd_cli.sim.scenario import STREAMS, substeps
from stbphd_cli.sim.seeding import TrialStreams
from stbphd_cli.sim.sensors import draw_noise, measure_batch, stack_noise
from stbphd_cli.streams import MeasurementBatch, control_input
from stbphd_cli.trial import TrialSpec, build_filter, known_start
from stbphd_cli.units import GRAVITY, from_cm


def supports(spec: TrialSpec) -> str | None:
    """None if the engine runs this job, else why not (it then runs trial by trial)."""
    from stbphd_cli.registry import FILTERS

    if spec.online_mass:
        return "mass=auto estimates each trial's mass from its own stream"
    if spec.source.name != "simulator":
        return "a recording is one stream"
    if spec.controller.name != "none":
        return "the closed loop steps the filter and the simulator together"
    if spec.dynamics.name != "point_mass":
        return f"dynamics={spec.dynamics.name} has no batched integrator"
    if not issubclass(FILTERS.get(spec.filter.name), ChunkFilter):
        return f"filter={spec.filter.name} has no batched kernel"
    return None


@dataclass(frozen=True)
class Job:
    """What every chunk of a job shares: the spec, the filter's prior covariance and its
    default filter, the cut's geometry (None when each trial draws its shape), the plan's
    profile on the simulator's grid, the step times of the disturbance."""

    spec: TrialSpec
    P0: np.ndarray
    mass: float
    volume: float
    filt: object
    geometry: object
    profile: object
    times: np.ndarray
    s: int


def prepare(spec: TrialSpec) -> Job:
    mass, volume = mass_and_volume(spec.meat)
    s = substeps(spec)
    dt = float(spec.tau) / s
    lift = from_cm(float(spec.meat.initial_speed_cm_s))
    profile = plan_profile(spec.gripper, lift, float(spec.T), dt)
    geometry = cut_geometry(spec.meat, None) if spec.meat.shape == "box" else None
    filt = build_filter(spec, mass, x0_known=known_start(spec))[0]
    n_fine = profile.t.size - 1
    return Job(
        spec,
        prior_cov(spec.filter),
        mass,
        volume,
        filt,
        geometry,
        profile,
        step_times(n_fine, dt),
        s,
    )


def _multivariate_normal(rng: np.random.Generator, factor: np.ndarray) -> np.ndarray:
    """rng.multivariate_normal(zeros, P0) for P0 = factor factor^T with numpy's factor
    (u sqrt(s) of the SVD): the same draw and the same arithmetic, without the per-call
    decomposition (tested)."""
    x = rng.standard_normal(factor.shape[0]).reshape(-1, factor.shape[0])
    return (np.zeros(factor.shape[0]) + x @ factor.T).reshape(factor.shape[0])


def filter_stage(
    job: Job, meas: MeasurementBatch, m0: np.ndarray, fmass: np.ndarray
) -> tuple[StreamOutput, np.ndarray]:
    """The job's filter over B trials' measurements from the priors m0 (B, 6), each with
    the model of the mass it is given (fmass (B,)); its outputs and seconds per trial."""
    u = control_input(meas.force, fmass[:, None, None])
    inp = ChunkInputs(u, meas.available, meas.obs, meas.off, noise_per_trial(job, fmass),
                      np.zeros(fmass.size, dtype=np.uint64))  # fmt: skip
    t0 = time.perf_counter()
    out = job.filt.run_chunk(inp, m0, job.P0, slots=4)
    return StreamOutput(*out), np.full(fmass.size, (time.perf_counter() - t0) / fmass.size)


def no_filter(
    job: Job, meas: MeasurementBatch, m0: np.ndarray, fmass: np.ndarray
) -> tuple[StreamOutput, np.ndarray]:
    """filter_stage's stand-in while the filter compiles in another process (warm_up):
    no estimates, typed as the filter's."""
    return StreamOutput.empty(*meas.available.shape, 4), np.zeros(fmass.size)


def compile_filter(spec: TrialSpec) -> None:
    """Run the job's filter once on a motionless stream (zero truth, drawn noise): its
    kernels compile into numba's cache. What warm_up runs in a second process while the
    first compiles the simulator and the metrics; a failure here only means the first
    process compiles the filter itself."""
    try:
        job = prepare(spec)
        n = (job.profile.t.size - 1) // job.s
        rng = TrialStreams(spec.seed, np.array([0]), STREAMS)(0)
        noise = stack_noise([draw_noise(spec.sensor, spec.dropout, n, rng)])
        zeros = np.zeros((1, n, 3))
        meas = measure_batch(zeros, zeros, zeros, noise, float(spec.sensor.p_detect))
        filter_stage(job, meas, np.zeros((1, 6)), np.array([job.mass]))
    except Exception:  # noqa: BLE001 -- the caller compiles what is missing
        pass


def compile_filter_elsewhere(spec: TrialSpec) -> subprocess.Popen:
    """compile_filter(spec) in a fresh interpreter (python -m stbphd_cli.engine, the spec
    pickled on its stdin; silent); wait() on it before the filter runs here."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "stbphd_cli.engine"],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    with proc.stdin:
        proc.stdin.write(pickle.dumps(spec))
    return proc


def run_chunk(job: Job, trials: np.ndarray, stage: Callable = filter_stage) -> TrialArrays:
    """The trials `trials` (B,) of the job, batched (module docstring); `stage` runs the
    filter (filter_stage, or no_filter)."""
    spec, B = job.spec, len(trials)
    meat_p, tau, s = spec.meat, float(spec.tau), job.s
    world = spec.world
    ideal = worlds.is_ideal(world)
    n = (job.profile.t.size - 1) // s
    used = tuple(x for x in STREAMS if x != "particles" and (x != "world" or not ideal))
    streams = TrialStreams(spec.seed, trials, STREAMS, used)
    u_, s_, vh = np.linalg.svd(job.P0)
    factor = u_ * np.sqrt(s_)

    # per trial, in Python: every draw
    fields, angles, cuts = [], np.empty((B, int(meat_p.claws))), []
    dist, noises, draws_all, normals = [], [], [], []
    for i in range(B):
        rng = streams(i)
        draws = None if ideal else worlds.draw_world(world, n, tau, rng["world"])
        draws_all.append(draws)
        if job.geometry is not None:
            field, angles[i] = draw_field_and_angles(meat_p, job.geometry, rng["meat"])
            fields.append(field)
        else:  # a drawn shape: the whole cut, claws included, trial by trial
            from stbphd_cli.sim.meat import build_meat

            cuts.append(build_meat(meat_p, rng["meat"]))
        dist.append(draw_disturbance(spec.dynamics, job.mass, rng["dynamics"]))
        noises.append(draw_noise(spec.sensor, spec.dropout, n, rng, draws))
        normals.append(_multivariate_normal(rng["filter"], factor))

    # the cuts and their claws
    if job.geometry is not None:
        offsets = np.stack(
            [cut_offset(meat_p, job.geometry, r) for r in _relative(fields, job.geometry.points)]
        )
        half = np.ascontiguousarray(np.broadcast_to(job.geometry.shape.half, (B, 3)))
        local = box_claw_points(half, angles, float(meat_p.claw_height_frac))
        cuts = [
            assemble_cut(meat_p, job.geometry, fields[i], offsets[i], local[i]) for i in range(B)
        ]
    claws = np.stack([c.claws for c in cuts])
    cog0 = np.stack([c.cog0 for c in cuts])
    density_offset = np.stack([c.density_offset for c in cuts])
    starts = np.stack([c.grip_centre0 for c in cuts])  # each trial's own mean, as it adds

    # the plans and the point-mass integration on the fine grid
    plan = place_plan(job.profile, starts)  # p (B, M+1, 3); t, v, a shared
    k, c = compliance(spec.dynamics, job.mass)
    M = np.full(B, job.mass)
    D = np.stack([disturbance_series(a, f, ph, job.times) for a, f, ph in dist])
    a_mg = np.ascontiguousarray(np.broadcast_to(plan.a[:-1] - GRAVITY, D.shape))
    p_hold = plan.p[:, :-1] + (cog0 - plan.p[:, 0])[:, None, :]
    v_p = np.ascontiguousarray(np.broadcast_to(plan.v[:-1], D.shape))
    v0 = np.ascontiguousarray(np.broadcast_to(plan.v[0], (B, 3)))
    cog, vel, force = integrate_batch(
        M, np.full(B, k), np.full(B, c), tau / s, a_mg, p_hold, v_p, D, cog0, v0
    )
    torque = np.cross(cog[:, :-1] - plan.p[:, :-1], force)
    centroid = cog - density_offset[:, None, :]

    # the sensors
    t = plan.t if s == 1 else np.arange(n + 1) * tau
    noise = stack_noise(noises)
    p_detect = float(spec.sensor.p_detect)
    if ideal:
        meas = measure_batch(cog[:, s::s], force[:, ::s], torque[:, ::s], noise, p_detect)
    else:
        target = np.stack(
            [worlds.camera_target(world, cog[i, s::s], centroid[i, s::s]) for i in range(B)]
        )
        F = np.stack(
            [worlds.ft_signal(world, draws_all[i], force[i], plan.a[:-1], tau) for i in range(B)]
        )
        p = worlds.detect_probability(world, p_detect, t[1:], None)
        meas = measure_batch(target, F, torque[:, ::s], noise, np.broadcast_to(p, (B, n)))

    # the filter: one model per mass it is given
    m0 = np.concatenate([cog0, vel[:, 0]], axis=1) + np.stack(normals)
    fmass = np.array(
        [job.mass if d is None else worlds.filter_mass(world, d, job.mass) for d in draws_all]
    )
    out, seconds = stage(job, meas, m0, fmass)

    zeros = np.zeros((B, n, 2))
    return TrialArrays(
        np.asarray(trials, dtype=np.int64),
        np.broadcast_to(t, (B, n + 1)),
        cog[:, ::s],
        vel[:, ::s],
        plan.p[:, ::s],
        np.broadcast_to(plan.v[::s], (B, n + 1, 3)),
        force[:, ::s],
        torque[:, ::s],
        M,
        np.full(B, job.volume),
        claws,
        meas,
        out.est,
        out.n_est,
        out.est_cov,
        out.kl,
        out.compensated,
        out.ref,
        seconds,
        m0,
        fmass,
        np.zeros(B),
        zeros,
        zeros,
        True,
    )


def _relative(fields: list, points: np.ndarray, block: int = 64) -> np.ndarray:
    """DensityField.relative of every field at the points (N, 3): (B, N). The phases of a
    block of fields at a time, in one reused buffer, so the (B, N, modes) array is never
    whole."""
    out = np.empty((len(fields), points.shape[0]))
    buf = np.empty((min(block, len(fields)), points.shape[0], fields[0].k.shape[0]))
    for b0 in range(0, len(fields), block):
        part = fields[b0 : b0 + block]
        for j, f in enumerate(part):
            f.phases(points, out=buf[j])
        amp = np.array([f.amplitude for f in part])
        out[b0 : b0 + len(part)] = relative_batch(buf[: len(part)], amp)
    return out


def noise_per_trial(job: Job, fmass: np.ndarray) -> np.ndarray:
    """[q, q_miss] (B, 2) of the filter's model for the mass each trial gives it."""
    spec, fc = job.spec, job.spec.filter
    kin = job.filt.model.kinematic
    sigma_k = float(np.sqrt(job.filt.model.q)) if kin else None
    q = [
        process_intensity(m, float(spec.sensor.force_std), float(fc.accel_std), sigma_k)
        for m in fmass
    ]
    return np.column_stack([q, np.full(fmass.size, job.filt.q_miss)])


if __name__ == "__main__":  # compile_filter_elsewhere's child
    compile_filter(pickle.load(sys.stdin.buffer))
