"""`stbphd warmup [overrides]`: compile, ahead of time, every kernel path a config will use
(its filter, world and sensors, the closed loop if it has a controller; every job of an
experiment's sweep or of comma-separated values), so that a cluster job or a robot cell
pays the numba compilation before it runs (stbphd_cli/run.py warm_up; the cache is
NUMBA_CACHE_DIR, stbphd_cli/__init__.py). The overrides are those of `stbphd run`; nothing
is written but the cache."""

from __future__ import annotations

import sys
import time

from stbphd_cli.commands import config_dir, fail

USAGE = """usage: stbphd warmup [overrides]

Compile the numba kernels every job of `stbphd run [overrides]` would use (a sweep's
comma-separated values and an experiment's jobs included), into the numba cache, so that
the first real run does not wait for them. Example:
  stbphd warmup experiment=table4
  stbphd warmup filter=lmb,smc_phd controller=posture
"""


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0
    flags = [a for a in argv if a.startswith("-")]
    if flags:
        return fail(f"{flags[0]}: unknown option (stbphd warmup takes the overrides of run)")
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException, MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.commands.run import _missing, _one_line, job_overrides, refused_overrides
    from stbphd_cli.config import register_configs, validate
    from stbphd_cli.load_file import apply_load
    from stbphd_cli.pipeline import prepare, resolve
    from stbphd_cli.run import WARMED, warm_key, warm_up
    from stbphd_cli.threads import small_dense

    register_configs()
    problem = refused_overrides(argv)
    if problem:
        return fail(problem)
    try:
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            cfgs = []
            for job in job_overrides(argv, multirun=True):
                cfg = compose("config", overrides=job)
                errors = validate(cfg)
                if errors:
                    return fail("; ".join(errors) + f" (job {' '.join(job)})")
                cfgs.append(apply_load(cfg))
    except MissingConfigException as e:
        return fail(_missing(e))
    except (HydraException, OmegaConfBaseException, KeyError, ValueError) as e:
        return fail(_one_line(e))
    done = set()
    for cfg in cfgs:
        try:
            job = prepare(resolve(cfg))
        except ValueError as e:
            return fail(_one_line(e))
        key = warm_key(job)
        if key in done:
            continue
        done.add(key)
        fresh = key not in WARMED
        t0 = time.perf_counter()
        with small_dense():
            warm_up(job, cfg)
        what = ", ".join(
            f"{k}={v}" for k, v in zip(("filter", "dynamics", "world"), key[:3], strict=True)
        )
        state = f"ready ({time.perf_counter() - t0:.1f} s)" if fresh else "ready"
        print(f"{what}, controller={cfg.controller.name}: {state}", file=sys.stdout)
    print(f"stbphd warmup: {len(done)} path(s) compiled or loaded from the numba cache")
    return 0
