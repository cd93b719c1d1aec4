"""Benchmark load identification (issue 17): offline least squares over 10,000 samples and
the online (recursive) update per sample. Prints a Markdown table (medians of --repeats).

    .venv/bin/python scripts/bench_identify.py [--repeats 7] [--samples 10000]

Targets: offline <= 50 ms for 10,000 samples; online <= 10 us a sample.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from stbphd_cli.recordings.identify import (
    RecursiveLoad,
    gravity_in_sensor,
    identify_load,
    static_stretches,
    track_mass,
)
from stbphd_cli.recordings.poses import pose_recording, random_quats


def timed(fn, repeats: int) -> float:
    fn()  # warm (compiled kernels, caches)
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--samples", type=int, default=10000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    poses = args.samples // 50
    df = pose_recording(
        2.0,
        np.array([0.01, -0.02, 0.08]),
        np.ones(3),
        np.zeros(3),
        random_quats(poses, rng),
        rng,
        hold=50,
        move=0,
    )
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(df[["qx", "qy", "qz", "qw"]].to_numpy()).as_matrix()
    F, T = df[["fx", "fy", "fz"]].to_numpy(), df[["tx", "ty", "tz"]].to_numpy()
    t = df["time"].to_numpy()
    n = len(df)
    labels = np.repeat(np.arange(poses), 50)
    solve = timed(lambda: identify_load(F, T, gravity_in_sensor(R), labels), args.repeats)
    rule = timed(lambda: static_stretches(t, F, R), args.repeats)
    g = gravity_in_sensor(R)

    def online():
        est = RecursiveLoad()
        for k in range(n):
            est.update(F[k], g[k])

    rls = timed(online, args.repeats) / n
    track = timed(lambda: track_mass(F, g, 0.05, 1.0), args.repeats) / n
    print(f"## Load identification ({time.strftime('%Y-%m-%d')}, median of {args.repeats})\n")
    print("| what | measured | target |\n|---|---|---|")
    print(f"| offline least squares, {n} samples | {solve * 1e3:.1f} ms | <= 50 ms |")
    print(f"| static-stretch rule, {n} samples | {rule * 1e3:.1f} ms | |")
    print(f"| online update (RecursiveLoad.update) | {rls * 1e6:.2f} us a sample | <= 10 us |")
    print(f"| mass=auto's track_mass (update + history) | {track * 1e6:.2f} us a sample | |")


if __name__ == "__main__":
    main()
