"""`stbphd track REC [overrides] --out est.parquet [--realtime]`: replay a recording (CSV,
Parquet or a ROS 2 bag) through the online Tracker, one update per step, and write one row
per step.

The recording is read, checked and put on the tau grid exactly as `stbphd run
source=recording recording.path=REC` reads it (recordings/readers.py: the same config keys
and defaults, the same prior), and the Tracker runs the same filter with the same told noise
(online/build.py), so without overrides its estimates are the run's trials.parquet estimates
(to rounding of the steps' tau, taken here from the grid's timestamps). `--realtime` paces
the updates at the recording's own clock instead of as fast as possible.

Columns: time_s; est_x_m, est_y_m, est_z_m, est_vx_m_s, est_vy_m_s, est_vz_m_s (NaN where
not valid); cov_<a>_<b>_<unit> the 21 distinct entries of the 6 x 6 covariance of [r, v];
valid, force_used, n_obs, n_est; kl, compensated, ref_x_m, ref_y_m, ref_z_m (STB-PHD's; NaN
and False for other filters); update_us the update's wall-clock time (the one column that
differs between two replays).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

from stbphd_cli.commands import fail, one_line

SUMMARY = "replay a recording or bag through the online Tracker: one estimate a step"
STATE = ("x", "y", "z", "vx", "vy", "vz")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (not argparse's usage block)
        raise ValueError(message)


def parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="stbphd track",
        description=__doc__.split("\n\n")[0],
        epilog="overrides: the keys of `stbphd run` (stbphd run --cfg job lists them)",
    )
    p.add_argument("recording", help="CSV, Parquet or ROS 2 bag (docs/recordings.md)")
    p.add_argument("overrides", nargs="*", help="config overrides, key=value")
    p.add_argument("--out", required=True, help="the Parquet file to write (atomically)")
    p.add_argument("--realtime", action="store_true", help="pace updates at the recording's clock")
    return p


def cov_name(a: int, b: int) -> str:
    unit = {0: "m2", 1: "m2_s", 2: "m2_s2"}[(a >= 3) + (b >= 3)]
    return f"cov_{STATE[a]}_{STATE[b]}_{unit}"


def replay(trk, rec, realtime: bool = False) -> dict:
    """Every grid step of the recording through the tracker: the columns (module docstring)."""
    import numpy as np

    meas, n = rec.meas, rec.t.size
    rows, clock = np.empty((n, 50)), np.empty(n)
    start, t_first = time.perf_counter(), float(rec.t[0])
    for k in range(n):
        t = float(rec.t[k])
        force = meas.force[k] if meas.available[k] else None
        # a step whose F/T sample arrived had its camera frame, seen or not (the run's
        # missed detection); a lost step has neither
        cog = meas.obs[k, : meas.n_obs[k]] if meas.available[k] else None
        if realtime:
            time.sleep(max(0.0, (t - t_first) - (time.perf_counter() - start)))
        t0 = time.perf_counter_ns()
        est = trk.update(t, force_n=force, cog_m=cog)
        clock[k] = (time.perf_counter_ns() - t0) / 1e3
        rows[k] = est.raw
    cols = {"time_s": rec.t.astype(float)}
    for i, s in enumerate(STATE):
        cols[f"est_{s}_m" if i < 3 else f"est_{s}_m_s"] = rows[:, i]
    for a in range(6):
        for b in range(a, 6):
            cols[cov_name(a, b)] = rows[:, 6 + 6 * a + b]
    cols.update(
        valid=rows[:, 48] > 0,
        force_used=rows[:, 49] > 0,
        n_obs=np.asarray(meas.n_obs, dtype=np.int64),
        n_est=rows[:, 47].astype(np.int64),
        kl=rows[:, 45],
        compensated=rows[:, 46] > 0,
        ref_x_m=rows[:, 42],
        ref_y_m=rows[:, 43],
        ref_z_m=rows[:, 44],
        update_us=clock,
    )
    return cols


def main(argv: list[str]) -> int:
    if not [a for a in argv if not a.startswith("-")] and not {"-h", "--help"} & set(argv):
        return fail("REC: give the recording to replay (stbphd track --help)")
    try:
        args = parser().parse_intermixed_args(argv)
    except SystemExit as e:  # --help
        return int(e.code or 0)
    except ValueError as e:
        return fail(f"{e} (stbphd track --help)")
    fixed = ("source", "recording.path")
    clash = [o for o in args.overrides if o.split("=", 1)[0].lstrip("+") in fixed]
    if clash:
        return fail(
            f"{clash[0]}: the recording is the positional REC (track reads source=recording)"
        )
    import pandas as pd
    from omegaconf import OmegaConf

    from stbphd_cli.io import write_parquet
    from stbphd_cli.online import Tracker, build
    from stbphd_cli.sweep import job_hash

    path = args.recording
    value = f"'{path}'" if "'" not in path else path
    try:
        cfg = build.compose(["source=recording", f"recording.path={value}", *args.overrides])
        setup = build.setup_of(cfg, load=True)
    except (ValueError, OSError) as e:  # RecordingError is a ValueError
        return fail(one_line(e))
    rec, tau = setup.job.recording, float(setup.job.spec.tau)
    world = replace(setup, glue=build.world_glue(setup.glue))
    # the recording's forces are already in the world frame, signed and unbiased; the prior
    # is the run's, one tau before the first step (pipeline/recorded.py)
    trk = Tracker.from_setup(world, prior_state=rec.prior, prior_t_s=float(rec.t[0]) - tau)
    trk.warmup()
    cols = replay(trk, rec, args.realtime)
    df = pd.DataFrame(cols)
    write_parquet(df, args.out, OmegaConf.to_yaml(cfg, resolve=True), job_hash(cfg))
    us = df["update_us"].to_numpy()
    print(
        f"stbphd track: {len(df)} steps of {setup.name} -> {args.out} (update median "
        f"{float(pd.Series(us).median()):.1f} us, max {us.max():.1f} us)",
        file=sys.stderr,
    )
    return 0
