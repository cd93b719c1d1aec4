"""What the compiled kernels share: the decorator of helpers called only from compiled code,
numpy's summation order, the calling thread's CPU clock, and a runner of a kernel over
slices of a batch on threads.

Kernels that must reproduce numpy's numbers add as numpy does: `pairwise_sum` is numpy's
pairwise summation (the order np.sum and np.mean add in, and a row sum along a contiguous
last axis; tested against them for many lengths).
"""

from __future__ import annotations

import ctypes
import functools
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from llvmlite import ir
from numba import config, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from stbphd_cli.threads import job_threads

# Helpers are called from compiled code only: no CPython or C entry points to build (each
# costs ~40 ms of compilation).
inner = njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
# ... and the small ones a kernel calls per component per step, inlined into it by numba
# (inline="always", the same arithmetic bit for bit): a call of a helper with array
# arguments pays an NRT_incref/NRT_decref pair per array that numba's reference-count pruning
# leaves in these loops, atomic operations that took as much time as the STB-PHD kernel's
# arithmetic (perf, docs/performance.md). Inlining costs compilation time at every call
# site, so it is kept to the hot helpers (the PHD kernels' algebra and per-step helpers,
# the scoring's per-step distances), not the particle filter's (its compilation took 30x).
inlined = njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, inline="always")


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


def _blas_without_scipy_linalg() -> None:
    """numba.np.linalg.ensure_blas, the same answer without importing scipy.linalg. numba
    asks it once when its CPU target loads (numba.np.arraymath: is np.dot available?) and
    again when it compiles a function calling BLAS; the original imports
    scipy.linalg.cython_blas, and with it all of scipy.linalg: ~0.25 s of every run's
    start, for kernels none of which calls BLAS (a kernel that does gets the module from
    numba's own C helpers on its first call, as before). This checks that the module is
    installed (its file) and keeps numba's own guard against a BLAS of the other integer
    width; ImportError as the original when there is none."""
    import importlib.util
    import os

    spec = importlib.util.find_spec("scipy")
    roots = list(spec.submodule_search_locations or []) if spec else []
    linalg = [os.path.join(r, "linalg") for r in roots if os.path.isdir(os.path.join(r, "linalg"))]
    if not any(n.startswith("cython_blas.") for d in linalg for n in os.listdir(d)):
        raise ImportError("scipy 0.16+ is required for linear algebra")
    check = getattr(_nplinalg, "_check_lapack_int_width", None)
    if check is not None:
        check()


# installed before numba's CPU target first loads (at the first compiled call), which is
# after every kernel module imported this one; left alone if numba has no such function
import numba.np.linalg as _nplinalg  # noqa: E402

if callable(getattr(_nplinalg, "ensure_blas", None)):
    _nplinalg.ensure_blas = _blas_without_scipy_linalg


def _load_own_kernel(self, sig, target_context):
    """numba's Cache.load_overload for this package's kernels, without the refresh of the
    CPU target's registries it starts with. The refresh imports and installs every typing
    and lowering registry numba has (~0.2 s of a run's start, measured), which only a
    compilation needs (numba's compiler refreshes both contexts itself when it starts); a
    cached kernel needs at run time the symbols of numba's runtime (NRT: rtsys.initialize,
    what the refresh does first), of its C helpers and of libm, which the target installs
    when it is made. Every kernel of this package is loaded this way in the tests' fresh
    processes. Any other function (a user's plugin, whose kernel might use typed containers
    or string hashing, whose symbols a registry adds) loads as numba loads it."""
    module = getattr(self._py_func, "__module__", "") or ""
    if not module.startswith("stbphd_cli."):
        return _numba_load_overload(self, sig, target_context)
    _rtsys.initialize(target_context)
    with self._guard_against_spurious_io_errors():
        return self._load_overload(sig, target_context)


import numba.core.caching as _caching  # noqa: E402
from numba.core.runtime import rtsys as _rtsys  # noqa: E402

_numba_load_overload = getattr(_caching.Cache, "load_overload", None)
if all(
    callable(getattr(_caching.Cache, name, None))
    for name in ("load_overload", "_load_overload", "_guard_against_spurious_io_errors")
):
    _caching.Cache.load_overload = _load_own_kernel

# the thread's CPU clock, as time.thread_time reads it (clock_gettime; None where the platform
# has no such clock: a kernel's time is then NaN, not a made-up number)
THREAD_CLOCK = getattr(time, "CLOCK_THREAD_CPUTIME_ID", None)
if THREAD_CLOCK is not None:  # the symbol for the compiled code, cached code included
    import llvmlite.binding as _llvm

    _llvm.add_symbol(
        "clock_gettime", ctypes.cast(ctypes.CDLL(None).clock_gettime, ctypes.c_void_p).value
    )


@intrinsic
def _clock(typingctx):
    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        if THREAD_CLOCK is None:
            return ir.Constant(f64, float("nan"))
        i32, i64 = ir.IntType(32), ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])  # (tv_sec, tv_nsec), 64-bit POSIX
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(i32, [i32, timespec.as_pointer()]), "clock_gettime"
        )
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(i32, THREAD_CLOCK), ts])
        sec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 0)), f64)
        nsec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 1)), f64)
        return builder.fadd(sec, builder.fmul(nsec, ir.Constant(f64, 1e-9)))

    return types.float64(), codegen


@intrinsic
def borrowed(typingctx, a):
    """A view of the array `a` that holds no reference to its memory (its meminfo null), for
    a kernel's hot loops: numba counts a reference for every array a variable takes or a
    helper is given, an atomic NRT_incref/NRT_decref pair, and in these loops its pruning
    leaves many (perf: two thirds of the STB-PHD kernel's time, docs/performance.md). The
    view is valid while `a`'s owner lives: an argument of the kernel, or a local array the
    kernel still uses after the view's last use (phd_advance's scratch, allocated once a
    block and carved again by every trial, so it lives through the trial loop). Never
    return one or keep it past its owner."""
    if not isinstance(a, types.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, value=args[0])
        out = context.make_array(signature.return_type)(context, builder)
        context.populate_array(
            out,
            data=src.data,
            shape=src.shape,
            strides=src.strides,
            itemsize=src.itemsize,
            meminfo=None,
            parent=None,
        )
        return out._getvalue()

    return a(a), codegen


@inner
def thread_clock():
    """The CPU time (s) of the calling thread, from compiled code: clock_gettime of
    CLOCK_THREAD_CPUTIME_ID, what time.thread_time reads (tested against it). A kernel
    times each trial with it (compiled/__init__.py: ChunkOutputs.seconds): what the trial's
    computation cost, whatever else ran on the machine, without the ~9 us a call from
    Python costs in argument checks."""
    return _clock()


def threads() -> int:
    """Threads a batch runs on: the job's share of the cores (threads.job_threads), at most
    NUMBA_NUM_THREADS."""
    return max(1, min(int(config.NUMBA_NUM_THREADS), job_threads()))


BLOCKS_PER_THREAD = 4
# Work below this (s, estimated from the first block) runs on the calling thread: handing a
# block to a pool thread costs ~20-50 us, more than a small block's work (one closed-loop
# step of a Kalman filter over 100 trials is ~50 us in all).
INLINE_S = 2e-3


def on_threads(kernel, B: int, *args) -> None:
    """kernel(b0, b1, *args) on contiguous blocks of the B trials, BLOCKS_PER_THREAD blocks
    per thread taken from one queue (the kernels release the GIL and write only their own
    trials' rows). Small blocks rather than one slice a thread: when another process holds
    a core, the thread sharing it takes fewer blocks instead of making the others wait.
    The first block runs on this thread; when it shows the whole to be below INLINE_S, so
    does the rest. Which thread runs a trial never changes its numbers."""
    n = min(threads(), B)
    if n <= 1:
        kernel(0, B, *args)
        return
    edges = np.unique(np.linspace(0, B, n * BLOCKS_PER_THREAD + 1).astype(np.int64))
    blocks = list(zip(edges[:-1], edges[1:], strict=True))
    # the first block here, timed: if the whole would be small, the rest here as well
    t0 = time.perf_counter()
    kernel(*blocks[0], *args)
    if (time.perf_counter() - t0) * len(blocks) < INLINE_S:
        for a, b in blocks[1:]:
            kernel(a, b, *args)
        return
    jobs = [_pool(n).submit(kernel, a, b, *args) for a, b in blocks[1:]]
    for job in jobs:
        job.result()


@functools.cache
def _pool(n: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(n, thread_name_prefix="stbphd-kernel")
