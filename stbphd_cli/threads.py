"""How many threads a job's numerical work uses, so that it fits the machine.

Two kinds of work, two rules:
- small dense algebra (a trial's Rayleigh-Ritz update: a QR and products of a 27,783 x 34
  matrix; the filters' 6 x 6 numpy paths) runs on ONE BLAS thread: at these sizes a second
  thread saves little, and when another process holds a core two OpenBLAS threads spin for
  the one that is free (measured: 20 reduced FEM trials at 21^3 took 9.3 s on one thread,
  35-54 s on two with one core busy). `small_dense()` holds that limit for a job's trials.
- big factorisations (a mesh's sparse Cholesky / PARDISO, its Lanczos modes) and the
  compiled kernels' trial slices use the job's share of the cores, `job_threads()`: the
  cores this process may run on (its CPU affinity) divided by the sweep's parallel jobs
  (STBPHD_PARALLEL_JOBS, set from hydra.launcher.n_jobs by a launcher), at least one.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterator

JOBS_ENV = "STBPHD_PARALLEL_JOBS"
BLAS_ENV = "OPENBLAS_NUM_THREADS"


def blas_starts_single() -> None:
    """OPENBLAS_NUM_THREADS=1 unless the user set it; call before numpy loads (the CLI does).
    OpenBLAS otherwise starts a thread per core when it loads, twice (numpy's and scipy's
    copies), and they spin on the cores while the command's modules load and its config
    composes (perf: 17 % of the first second's samples; `stbphd run trials=10` 0.98 -> 0.78
    s, docs/performance.md). Work that wants more threads asks for them (big_solves:
    threadpoolctl raises the count, which starts the threads then); a trial's algebra runs
    on one anyway (small_dense). A launcher's worker processes inherit the setting."""
    os.environ.setdefault(BLAS_ENV, "1")


def cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def parallel_jobs() -> int:
    """Jobs of a sweep running at once on this machine (1 unless a launcher says so)."""
    try:
        return max(1, int(os.environ.get(JOBS_ENV, "1")))
    except ValueError:
        return 1


def job_threads() -> int:
    """This job's share of the cores: cores() // parallel_jobs(), at least 1."""
    return max(1, cores() // parallel_jobs())


@contextlib.contextmanager
def small_dense() -> Iterator[None]:
    """BLAS on one thread inside (threadpoolctl; restored on exit)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def big_solves() -> Iterator[None]:
    """BLAS (and MKL's PARDISO) on the job's share of the cores inside."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=job_threads(), user_api="blas"):
        yield
