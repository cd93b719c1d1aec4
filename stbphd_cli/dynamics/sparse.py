"""Sparse SPD solves for the deformable backends, the fastest available first:
CHOLMOD (scikit-sparse; `make cholmod` builds it where the machine allows), then Intel MKL
PARDISO (pypardiso, the `fem` extra: wheels only, what a pip-only user gets), then scipy's
SuperLU tuned for a symmetric matrix (the minimum-degree ordering of A^T + A, symmetric
mode, no pivoting: 2.7-3x faster than its default COLAMD here). The choice is logged once.
Measured at 31^3 nodes (K + K_c, 89,373 DOF, 24 right-hand sides; docs/performance.md)."""

from __future__ import annotations

import logging
import os
import platform
from typing import TYPE_CHECKING, Callable

import numpy as np

if TYPE_CHECKING:  # scipy is imported where it is used: a point-mass run never loads it
    import scipy.sparse as sp

from stbphd_cli.threads import big_solves

log = logging.getLogger("stbphd")
_LOGGED: set[str] = set()
SOLVERS = ("cholmod", "pardiso", "splu")


def openblas_coretype(cpuinfo: str = "/proc/cpuinfo") -> str | None:
    """The OpenBLAS kernel family this CPU can run, from its instruction-set flags:
    SkylakeX (AVX-512 F/BW/VL/DQ), Haswell (AVX2 + FMA), else None (leave detection alone).

    Why: the system OpenBLAS that CHOLMOD links (Debian 0.3.21) does not know recent Xeon
    models (this machine: family 6, model 207) and falls back to its generic Prescott
    (SSE3) kernels; the 31^3 factorisation then takes 24 s instead of 9.5 s (measured).
    OPENBLAS_CORETYPE must be set before the library loads, i.e. before sksparse imports."""
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return None
    try:
        with open(cpuinfo) as f:
            flags = next((ln.split(":", 1)[1].split() for ln in f if ln.startswith("flags")), [])
    except OSError:
        return None
    if {"avx512f", "avx512bw", "avx512vl", "avx512dq"} <= set(flags):
        return "SkylakeX"
    if {"avx2", "fma"} <= set(flags):
        return "Haswell"
    return None


def cholmod_cholesky():
    """scikit-sparse's `cholesky`, or None if it is not installed. Imports it with
    OPENBLAS_CORETYPE set from the CPU flags first (openblas_coretype), since the OpenBLAS it
    links reads the variable once, when it loads."""
    if "OPENBLAS_CORETYPE" not in os.environ and (core := openblas_coretype()):
        os.environ["OPENBLAS_CORETYPE"] = core  # a user's own setting wins
    try:
        from sksparse.cholmod import cholesky
    except ImportError:
        return None
    return cholesky


def have_cholmod() -> bool:
    return cholmod_cholesky() is not None


def have_pardiso() -> bool:
    try:
        import pypardiso  # noqa: F401
    except (ImportError, OSError):  # OSError: the MKL runtime library did not load
        return False
    return True


def available() -> list[str]:
    """The solvers this install has, fastest first."""
    have = {"cholmod": have_cholmod(), "pardiso": have_pardiso(), "splu": True}
    return [s for s in SOLVERS if have[s]]


def pardiso_factor(A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray]:
    """PARDISO's Cholesky (mtype 2: real SPD, which reads the upper triangle only)."""
    import scipy.sparse as sp
    from pypardiso import PyPardisoSolver

    U = sp.triu(A, format="csr")
    U.sort_indices()
    solver = PyPardisoSolver(mtype=2)
    solver.factorize(U)

    def solve(b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        return solver.solve(U, np.ascontiguousarray(b)).reshape(b.shape)

    return solve


def splu_factor(A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray]:
    """SuperLU with the options of a symmetric positive definite matrix."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    return splu(
        sp.csc_matrix(A),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    ).solve


def factorize(
    A: sp.spmatrix, prefer_cholmod: bool = True, solver: str = "auto"
) -> Callable[[np.ndarray], np.ndarray]:
    """A solver x = solve(b) for the symmetric positive definite A (b may be (n,) or (n, k)).
    solver: auto (the fastest available; prefer_cholmod=False skips CHOLMOD), or one of
    SOLVERS."""
    if solver == "auto":
        have = [s for s in available() if prefer_cholmod or s != "cholmod"]
        solver = have[0]
        if solver not in _LOGGED:
            _LOGGED.add(solver)
            log.info(
                "sparse Cholesky: %s%s",
                solver,
                ""
                if solver != "splu"
                else " (pip install 'stbphd[fem]' for PARDISO: 5-20x faster at 21^3-31^3)",
            )
    with big_solves():  # a factorisation is big work: the job's share of the cores
        if solver == "cholmod":
            import scipy.sparse as sp

            return cholmod_cholesky()(sp.csc_matrix(A))
        if solver == "pardiso":
            return pardiso_factor(A)
        if solver == "splu":
            return splu_factor(A)
    raise ValueError(f"solver={solver!r}: must be auto or one of {', '.join(SOLVERS)}")
