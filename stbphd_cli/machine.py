"""What decides the last bits of a run's numbers on this machine: its arithmetic identity.

Two machines give the same numbers bit for bit when the code that does the arithmetic is the
same code, not when the CPU has the same model name ("AMD EPYC" names several generations).
What chooses that code:
- numpy's SIMD dispatch (np.sin, np.exp, ... have AVX2 and AVX-512 implementations that
  round differently), the dispatch targets this CPU enables;
- the BLAS library and the kernel it picked (OpenBLAS's Haswell kernel fuses multiply-adds
  where its Sandybridge kernel does not; OPENBLAS_CORETYPE overrides the pick);
- numba's target CPU and features (NUMBA_CPU_NAME / NUMBA_CPU_FEATURES override the host);
- the C library's libm (glibc selects FMA variants of exp/log/sin at load time), and the
  versions of numpy, scipy, numba and MKL (PARDISO, the `fem` extra).
`arithmetic_identity()` collects them; equal identities mean bit-identical numbers for the
same command, different ones mean agreement to the tolerances the tests derive
(tests/test_golden.py) and the README states.
"""

from __future__ import annotations

import platform
from functools import cache


def numpy_simd() -> list[str]:
    """numpy's baseline and the dispatch targets this CPU enables."""
    try:
        from numpy._core import _multiarray_umath as mu
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as mu
    feats = mu.__cpu_features__
    return list(mu.__cpu_baseline__) + [t for t in mu.__cpu_dispatch__ if feats.get(t)]


def _load_scipy_blas() -> None:
    """Load scipy's BLAS library if scipy is installed, so that the identity names it whether
    or not this process has imported scipy yet (a point-mass run imports it late or never,
    the FEM early). A wheel's bundled OpenBLAS is loaded by path (3 ms, where importing
    scipy.linalg costs 0.2 s); another install's BLAS by importing scipy.linalg."""
    import ctypes
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("scipy")
    if spec is None or spec.origin is None:
        return
    found = sorted((Path(spec.origin).parent.parent / "scipy.libs").glob("libscipy_openblas*.so*"))
    if found:
        ctypes.CDLL(str(found[0]))
    else:
        import scipy.linalg  # noqa: F401


def _blas() -> list[str]:
    from threadpoolctl import threadpool_info

    _load_scipy_blas()

    return sorted(
        f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )


def _numba_target() -> str:
    import llvmlite.binding as ll
    from numba import config

    name = config.CPU_NAME or ll.get_host_cpu_name()
    feats = config.CPU_FEATURES
    if feats is None:
        feats = "" if config.CPU_NAME == "generic" else ll.get_host_cpu_features().flatten()
    return f"{name} [{feats}]"


@cache
def arithmetic_identity() -> dict[str, object]:
    """The facts that decide the arithmetic (module docstring), as a JSON-able dict."""
    import numba
    import numpy
    import scipy

    try:
        from importlib.metadata import version

        mkl = version("mkl")
    except Exception:  # noqa: BLE001 -- not installed
        mkl = None
    return {
        "machine": platform.machine(),
        "libc": " ".join(platform.libc_ver()),
        "numpy": numpy.__version__,
        "numpy_simd": numpy_simd(),
        "scipy": scipy.__version__,
        "blas": _blas(),
        "numba": numba.__version__,
        "numba_target": _numba_target(),
        "mkl": mkl,
    }
