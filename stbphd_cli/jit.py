"""What the compiled kernels share: the decorator of helpers called only from compiled code,
numpy's summation order, and a runner of a kernel over slices of a batch on threads.

Kernels that must reproduce numpy's numbers add as numpy does: `pairwise_sum` is numpy's
pairwise summation (the order np.sum and np.mean add in, and a row sum along a contiguous
last axis; tested against them for many lengths).
"""

from __future__ import annotations

import functools
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import config, njit

from stbphd_cli.threads import job_threads

# Helpers are called from compiled code only: no CPython or C entry points to build (each
# costs ~40 ms of compilation).
inner = njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)


@inner
def pairwise_sum(a, lo, n):
    """sum(a[lo : lo + n]) in numpy's order (pairwise, blocks of 128 with 8 accumulators)."""
    # one signature for the recursion: numba's cache cannot reload a recursive function
    # compiled for several argument types (it crashes)
    return _pairwise(a, np.int64(lo), np.int64(n))


@inner
def _pairwise(a, lo, n):
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[lo + i]
            r1 += a[lo + i + 1]
            r2 += a[lo + i + 2]
            r3 += a[lo + i + 3]
            r4 += a[lo + i + 4]
            r5 += a[lo + i + 5]
            r6 += a[lo + i + 6]
            r7 += a[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(a, lo, n2) + _pairwise(a, lo + n2, n - n2)


@njit(cache=True)
def numpy_sum(a):
    """np.sum of a 1-D array, compiled (the tests check it against numpy)."""
    return pairwise_sum(a, 0, a.shape[0])


def threads() -> int:
    """Threads a batch runs on: the job's share of the cores (threads.job_threads), at most
    NUMBA_NUM_THREADS."""
    return max(1, min(int(config.NUMBA_NUM_THREADS), job_threads()))


BLOCKS_PER_THREAD = 4
# Work below this (s, estimated from the first block) runs on the calling thread: handing a
# block to a pool thread costs ~20-50 us, more than a small block's work (one closed-loop
# step of a Kalman filter over 100 trials is ~50 us in all).
INLINE_S = 2e-3


def on_threads(kernel, B: int, *args, timed: bool = False) -> np.ndarray | None:
    """kernel(b0, b1, *args) on contiguous blocks of the B trials, BLOCKS_PER_THREAD blocks
    per thread taken from one queue (the kernels release the GIL and write only their own
    trials' rows). Small blocks rather than one slice a thread: when another process holds
    a core, the thread sharing it takes fewer blocks instead of making the others wait.
    timed: one call per trial instead, each timed by the CPU time of the thread that ran it
    (time.thread_time: what the trial's computation cost, whatever else ran in its chunk or
    on the machine; on an idle core it is the wall time), returning the seconds of every
    trial (B,). The first block
    runs on this thread; when it shows the whole to be below INLINE_S, so does the rest.
    Which thread runs a trial never changes its numbers."""
    n = min(threads(), B)
    seconds = np.zeros(B) if timed else None
    if n <= 1:
        _run_block(kernel, 0, B, args, seconds)
        return seconds
    edges = np.unique(np.linspace(0, B, n * BLOCKS_PER_THREAD + 1).astype(np.int64))
    blocks = list(zip(edges[:-1], edges[1:], strict=True))
    # the first block here, timed: if the whole would be small, the rest here as well
    t0 = time.perf_counter()
    _run_block(kernel, *blocks[0], args, seconds)
    if (time.perf_counter() - t0) * len(blocks) < INLINE_S:
        for a, b in blocks[1:]:
            _run_block(kernel, a, b, args, seconds)
        return seconds
    jobs = [_pool(n).submit(_run_block, kernel, a, b, args, seconds) for a, b in blocks[1:]]
    for job in jobs:
        job.result()
    return seconds


def _run_block(kernel, b0: int, b1: int, args: tuple, seconds: np.ndarray | None) -> None:
    if seconds is None:
        kernel(b0, b1, *args)
        return
    clock = time.thread_time
    for b in range(b0, b1):
        t0 = clock()
        kernel(b, b + 1, *args)
        seconds[b] = clock() - t0


@functools.cache
def _pool(n: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(n, thread_name_prefix="stbphd-kernel")
