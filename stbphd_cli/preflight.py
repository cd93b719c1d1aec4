"""The preflight: what a job will cost, from its size, before anything runs (`stbphd run`
calls `check` for every job of a sweep after config.validate).

Time. A trial-step of the pipeline (simulation, sensors, filter, metrics) costs what its
filter, world, controller and clutter cost (FILTER_US and the adders below, measured with
pipeline.run_chunk over 64 trials x 100 steps, medians of 3, warm kernels, on the 2-core
development machine on 2026-12-16); a particle filter adds PARTICLE_US per particle and
step; a deformable body adds its per-trial factorisation (FEM_TRIAL_S at 9 nodes a side,
growing as nodes^4: the fill of a nested-dissection Cholesky of a 3-D grid).

    seconds = JOB_S + trials (steps (c_step + SCORE_US) 1e-6 + c_trial)

SCORE_US holds the trajectory-set distance (metrics.set_distance) too: its nearest-point
search (scoring/kernels._nearest) measures a few pairs a point on a trajectory that moves
(0.5-0.7 us a step in all, measured at 2 x 10^3 to 10^6 steps). A trajectory that stays
inside its estimates' spread for the whole trial (a cut held still) makes it measure
nearly every pair, ~3 ns each, steps^2 a trial; the model does not assume that case.

The estimate is a model, good to a factor of about 2 on that machine (slower machines and a
loaded one take longer). A job estimated above `time_limit_h` hours (default 24) is refused
(one line, exit 2); above WARN_S seconds the run says its estimate on stderr before it
starts. `time_limit_h=...` raises the limit (it is not part of the config hash).

Memory: a chunk of trials' steps (the arrays ~1.5 kB a trial-step, plus 100 B per clutter
point), the summary rows (~1 kB a trial), the particles, the mixture or hypothesis arrays of
the filter, and a mesh's factorisation (~20 kB a node); refused above MEMORY_SHARE of the
machine's available memory.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import DictConfig

from stbphd_cli.config import steps_of

# us a trial-step, the pipeline end to end, by filter (open loop, ideal world, no clutter)
FILTER_US = {
    "stb_phd": 5.5,
    "gm_phd": 5.0,
    "kf": 3.1,
    "ukf": 5.0,
    "starting_point": 3.6,
    "phd_ha": 7.6,
    "lmb": 6.3,
    "smc_phd": 5.0,  # plus PARTICLE_US a particle
    "tpmbm": 16.2,
}
DEFAULT_US = 20.0  # a filter not measured here (a plugin's)
PARTICLE_US = 0.13  # smc_phd: (291 - 5) us over 2,000 + 200 birth particles
CLUTTER_US = 2.0  # each clutter point a step (docs/performance.md: +6 us for 3)
CLUTTER_PARTICLE = 0.25  # a particle step's relative cost per clutter point (x1.8 for 3)
WORLD_US = {"paper": 22.0}  # the paper's world over the ideal one (27.4 - 5.5)
CLOSED_LOOP_US = 54.0  # controller != none: the closed loop steps the chunk from Python
SCORE_US = 1.5  # the metrics (the set distance among them) and the grasp outcome, per step
FEM_TRIAL_S = 1.2  # dynamics fem / lattice at 9 nodes a side: the per-trial set-up
FEM_STEP_US = 1000.0  # ... and a step's solves, at 9 nodes
REDUCED_TRIAL_S = 0.65  # dynamics.mode=reduced
JOB_S = 3.0  # imports, composition, Hydra's directory, the warm-up, Parquet
WARN_S = 60.0
MEMORY_SHARE = 0.8  # of the machine's available memory a run may plan to use


@dataclass(frozen=True)
class Estimate:
    """A job's expected wall time (s) and peak memory (bytes), and what they come from."""

    seconds: float
    bytes: float
    what: str  # the size the time comes from
    size: str  # ... and the memory
    driver: str  # the setting that costs the most, to name in a refusal


def step_cost_us(cfg: DictConfig) -> tuple[float, str]:
    """us a trial-step of the job's pipeline (its deformable body's excluded), and the
    setting that makes up most of it."""
    f = cfg.filter
    clutter = float(cfg.sensor.clutter_rate)
    parts = {f"filter={f.name}": FILTER_US.get(f.name, DEFAULT_US) + CLUTTER_US * clutter}
    if "particles" in f:
        n = float(f.particles) + float(f.get("birth_particles", 0))
        key = f"filter.particles={f.particles}"
        parts[key] = PARTICLE_US * n * (1.0 + CLUTTER_PARTICLE * clutter)
    if cfg.world.name in WORLD_US:
        parts[f"world={cfg.world.name}"] = WORLD_US[cfg.world.name]
    if cfg.controller.name != "none":
        parts[f"controller={cfg.controller.name}"] = CLOSED_LOOP_US
    return sum(parts.values()), max(parts, key=parts.get)


def body_cost(cfg: DictConfig) -> tuple[float, float]:
    """(s a trial, us a step) of a deformable body; zeros for the point mass."""
    d = cfg.dynamics
    if "nodes" not in d:
        return 0.0, 0.0
    k = (float(d.nodes) / 9.0) ** 4
    if d.get("mode") == "reduced":
        return REDUCED_TRIAL_S * k, 0.0
    return FEM_TRIAL_S * k, FEM_STEP_US * k


def memory_bytes(cfg: DictConfig) -> tuple[float, str]:
    """Bytes a run holds at once, and the size they come from (module docstring)."""
    n, trials = steps_of(cfg), int(cfg.trials)
    B = min(trials, int(cfg.chunk))
    clutter = float(cfg.sensor.clutter_rate)
    f = cfg.filter
    state = 42 * 8 * B * float(f.get("max_components", 1))  # a 6-mean and a 6x6 a component
    if "max_hypotheses" in f:  # tpmbm: hypotheses x Bernoullis x (6 window)^2
        state += 8 * B * float(f.max_bernoullis) * (6.0 * float(f.window)) ** 2
    parts = {
        "steps": B * n * (1500.0 + 100.0 * clutter),
        "summary": trials * 1000.0,
        "particles": float(f.get("particles", 0)) * 6 * 8 * 8 * max(1.0, clutter),
        "filter": state,
        "mesh": 20e3 * float(cfg.dynamics.get("nodes", 0)) ** 3,
    }
    return sum(parts.values()), f"{B} trials at a time x {n:,} steps, clutter {clutter:g}"


def estimate(cfg: DictConfig) -> Estimate:
    """The job's Estimate (module docstring: the model)."""
    n, trials = steps_of(cfg), int(cfg.trials)
    step_us, driver = step_cost_us(cfg)
    trial_s, body_us = body_cost(cfg)
    per_trial = n * (step_us + body_us + SCORE_US) * 1e-6 + trial_s
    if body_us > step_us:
        driver = f"dynamics={cfg.dynamics.name} (dynamics.nodes={cfg.dynamics.nodes})"
    seconds = JOB_S + trials * per_trial
    mem, size = memory_bytes(cfg)
    what = f"{trials:,} trials x {n:,} steps, {(step_us + body_us) / 1e3:.3g} ms a trial-step"
    return Estimate(seconds, mem, what, size, driver)


def duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def available_memory() -> float:
    """MemAvailable of /proc/meminfo (bytes); inf where unknown."""
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float("inf")


def refusal(cfg: DictConfig, est: Estimate) -> str | None:
    """The one line refusing a job over the time limit or the memory share, or None."""
    limit_h = float(cfg.get("time_limit_h", 24.0))
    if est.seconds > 3600.0 * limit_h:
        return (
            f"trials={cfg.trials}: the run would take about {duration(est.seconds)} on this "
            f"machine ({est.what}), most of it from {est.driver}; over time_limit_h="
            f"{limit_h:g}: lower trials, T or that setting, or raise time_limit_h"
        )
    have = available_memory()
    if est.bytes > MEMORY_SHARE * have:
        return (
            f"trials={cfg.trials}: the run would hold about {est.bytes / 2**30:.1f} GiB "
            f"({est.size}); this machine has {have / 2**30:.1f} GiB available (a run may plan "
            f"{MEMORY_SHARE:.0%}): lower chunk, T, the clutter rate or the particles"
        )
    return None


def check(cfgs: list[DictConfig], jobs: int | None = None) -> tuple[str | None, str | None]:
    """(the refusal of the first job over a limit, or None; the estimate to say on stderr
    when the jobs together take over WARN_S, or None). A sweep's `cfgs` may be the jobs
    that cover each of its values (commands.run.covering) standing for all its `jobs`:
    the total is then their mean times `jobs`."""
    total = 0.0
    for cfg in cfgs:
        est = estimate(cfg)
        problem = refusal(cfg, est)
        if problem:
            return problem, None
        total += est.seconds
    n = jobs or len(cfgs)
    total *= n / max(1, len(cfgs))
    if total <= WARN_S:
        return None, None
    jobs = f"({n} jobs)" if n > 1 else f"({est.what}; most from {est.driver})"
    return None, (
        f"stbphd: this will take about {duration(total)} on this machine {jobs}; "
        "more than time_limit_h is refused"
    )
