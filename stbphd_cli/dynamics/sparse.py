"""Sparse SPD solves for the deformable backends: CHOLMOD (scikit-sparse) when it is
installed -- `make cholmod` installs it where the machine allows -- else scipy's SuperLU,
with one warning saying what that costs."""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

log = logging.getLogger("stbphd")
_WARNED: list[bool] = []


def have_cholmod() -> bool:
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


def factorize(A: sp.spmatrix, prefer_cholmod: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """A solver x = solve(b) for the symmetric positive definite A (b may be (n,) or (n, k))."""
    A = sp.csc_matrix(A)
    if prefer_cholmod and have_cholmod():
        from sksparse.cholmod import cholesky

        return cholesky(A)
    if not _WARNED:
        _WARNED.append(True)
        log.warning("CHOLMOD (scikit-sparse) is not installed: using scipy's splu, which at "
                    "31^3 nodes needs minutes and ~9 GiB per factorisation; `make cholmod` installs it")
    return splu(A).solve
