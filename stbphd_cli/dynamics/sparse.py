"""Sparse SPD solves for the deformable backends: CHOLMOD (scikit-sparse) when it is
installed -- `make cholmod` installs it where the machine allows -- else scipy's SuperLU,
with one warning saying what that costs."""

from __future__ import annotations

import logging
import os
import platform
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

log = logging.getLogger("stbphd")
_WARNED: list[bool] = []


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


def factorize(A: sp.spmatrix, prefer_cholmod: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """A solver x = solve(b) for the symmetric positive definite A (b may be (n,) or (n, k))."""
    A = sp.csc_matrix(A)
    cholesky = cholmod_cholesky() if prefer_cholmod else None
    if cholesky is not None:
        return cholesky(A)
    if not _WARNED:
        _WARNED.append(True)
        log.warning(
            "CHOLMOD (scikit-sparse) is not installed: using scipy's splu, which at "
            "31^3 nodes needs minutes and ~9 GiB per factorisation; `make cholmod` installs it"
        )
    return splu(A).solve
