"""Per-update latency of the online Tracker for every registered filter, and its cold start.

A held cut sways at 0.2 Hz; the wrench arrives at `--rate` (1 kHz) in the sensor frame of a
wrist that turns (a quaternion with every update), a camera frame at 30 Hz. Each update is
timed around `Tracker.update` alone -- the glue a node needs (quaternion to rotation, the
wrench to the world, the control input), the filter's kernel step and the estimate -- over
`--updates` (10^5) updates after warm-up, back to back, and reported as p50 / p99 / p99.9 /
max in us, with the mean error of the last tenth against the truth; then `--paced` (5,000)
updates paced at the rate with time.sleep between them, as a node waiting for its next
message runs them (the caches may have gone cold in between).

Cold start, in a fresh process per filter (numba's on-disk cache warm, as after the first
use on a machine): import, construction, warmup(), and the first update after warmup()
against the steady median (the "cold start after warmup" is their difference).

    .venv/bin/python scripts/bench_online.py [--updates 100000] [--rate 1000] [--filters a,b]

Prints a Markdown table (docs/online.md, docs/performance.md). Shared machine: run it once,
not in a loop; it reports medians and tails of what it measured, load included.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

M = 5.74
G = np.array([0.0, 0.0, -9.81])


def stream(rate: float, n: int, seed: int = 1):
    """times (n,), truth (n, 3), the sensor-frame force (n, 3), the wrist's quaternions
    (n, 4) xyzw, camera frames (n, 3) and which updates carry one (n,)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) / rate
    A, w = np.array([0.02, 0.01, 0.05]), 2 * np.pi * 0.2
    x = np.array([0.25, 0.20, 0.10]) + A * np.sin(w * t)[:, None]
    a = -A * w * w * np.sin(w * t)[:, None]
    F_world = M * (a - G) + rng.normal(0, 0.2, (n, 3))
    rot = Rotation.from_rotvec(np.column_stack([0.2 * np.sin(0.5 * t), 0.1 * np.cos(0.3 * t),
                                                0.3 * np.sin(0.1 * t)]))  # fmt: skip
    F_sensor = rot.inv().apply(F_world)  # what the sensor reads: R_ws^T F
    cam = np.arange(n) % max(1, round(rate / 30)) == 0
    return t, x, F_sensor, rot.as_quat(), x + rng.normal(0, 0.01, (n, 3)), cam


def latency(name: str, rate: float, n: int, paced: bool = False) -> dict:
    """Per-update microseconds over n updates of the stream, after warmup(): back to back,
    or paced at the rate (time.sleep until each sample is due, as a node waits for its
    next message)."""
    from stbphd_cli import Tracker

    t, x, F, q, Z, cam = stream(rate, n)
    trk = Tracker(name, mass_kg=M)
    trk.warmup()
    us = np.empty(n)
    err = np.full(n, np.nan)
    clock = time.perf_counter_ns
    start = time.perf_counter()
    for k in range(n):
        f, o, c = F[k], q[k], (Z[k] if cam[k] else None)
        if paced:
            time.sleep(max(0.0, start + k / rate - time.perf_counter()))
        a = clock()
        e = trk.update(t[k], force_n=f, cog_m=c, orientation_xyzw=o)
        us[k] = (clock() - a) / 1e3
        if e.valid:
            err[k] = np.linalg.norm(e.position_m - x[k])
    s = us[100:]  # the first frame initialises
    p50, p99, p999 = np.percentile(s, [50, 99, 99.9])
    return dict(p50=p50, p99=p99, p999=p999, max=s.max(), err_cm=100 * np.nanmean(err[-n // 10 :]))


COLD = """
import json, time
t0 = time.perf_counter()
from stbphd_cli import Tracker
t1 = time.perf_counter()
trk = Tracker({name!r}, mass_kg=5.74)
t2 = time.perf_counter()
trk.warmup()
t3 = time.perf_counter()
us = []
for k in range(200):
    cog = (0.25, 0.2, 0.1) if k % 33 == 0 else None
    a = time.perf_counter_ns()
    trk.update(0.001 * (k + 1), force_n=(0.0, 0.0, 56.3), cog_m=cog)
    us.append((time.perf_counter_ns() - a) / 1e3)
steady = sorted(us[2:])[len(us) // 2]
print(json.dumps(dict(imp=t1 - t0, build=t2 - t1, warm=t3 - t2, first=us[1], steady=steady)))
"""


def cold(name: str) -> dict:
    """Import, construction, warmup() (s) and the first update after warmup vs the median
    (us), in a fresh interpreter."""
    r = subprocess.run([sys.executable, "-c", COLD.format(name=name)], capture_output=True,
                       text=True, timeout=900, env=dict(os.environ))  # fmt: skip
    if r.returncode:
        raise RuntimeError(r.stderr.strip().splitlines()[-1])
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=100_000)
    ap.add_argument("--rate", type=float, default=1000.0, help="Hz")
    ap.add_argument("--filters", default=None, help="comma-separated (default: every filter)")
    ap.add_argument("--no-cold", action="store_true", help="skip the fresh-process start-up")
    ap.add_argument("--paced", type=int, default=5000, help="updates paced at the rate (0: none)")
    args = ap.parse_args(argv)
    from stbphd_cli.plugins import load_plugins
    from stbphd_cli.registry import FILTERS

    load_plugins()
    names = args.filters.split(",") if args.filters else FILTERS.names()
    print(f"{args.updates:,} updates at {args.rate:g} Hz, wrench in a turning sensor frame, "
          f"camera 30 Hz; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}\n")  # fmt: skip
    head = "| filter | p50 us | p99 us | p99.9 us | max us | error cm (last 10 %) |"
    paced_head = " paced p50 / p99 us |" if args.paced else ""
    cold_head = " import s | build s | warmup s | 1st update after warmup us |"
    print(head + paced_head + ("" if args.no_cold else cold_head))
    print("|---" * (6 + bool(args.paced) + (0 if args.no_cold else 4)) + "|")
    for name in names:
        r = latency(name, args.rate, args.updates)
        row = (f"| {name} | {r['p50']:.1f} | {r['p99']:.1f} | {r['p999']:.1f} | {r['max']:.0f} | "
               f"{r['err_cm']:.2f} |")  # fmt: skip
        if args.paced:
            p = latency(name, args.rate, args.paced, paced=True)
            row += f" {p['p50']:.1f} / {p['p99']:.1f} |"
        if not args.no_cold:
            c = cold(name)
            row += (f" {c['imp']:.2f} | {c['build']:.2f} | {c['warm']:.3f} | {c['first']:.1f} "
                    f"(median {c['steady']:.1f}) |")  # fmt: skip
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
