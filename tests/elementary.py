"""Whether numpy's elementary functions give the numbers compiled code gets from libm, and
numpy's AVX-512 dispatch targets on this CPU: the tests that compare a compiled kernel with
its numpy reference bit for bit ask these (numpy's AVX-512 loops round differently)."""

import numpy as np
from numba import njit

from stbphd_cli.machine import numpy_simd

# name -> numpy's function of x (uniform in [-700, 700)), the compiled one is libm's
FUNCTIONS = {
    "exp": lambda x: np.exp(x),
    "log": lambda x: np.log(np.abs(x)),
    "log1p": lambda x: np.log1p(-np.abs(x) / 800.0),
    "pow": lambda x: np.abs(x) ** 3.0,
    "cbrt": lambda x: np.abs(x) ** (1.0 / 3.0),
}


@njit(cache=True)
def _libm(x):
    out = np.empty((5, x.size))
    for i in range(x.size):
        a = abs(x[i])
        out[0, i] = np.exp(x[i])
        out[1, i] = np.log(a)
        out[2, i] = np.log1p(-a / 800.0)
        out[3, i] = a**3.0
        out[4, i] = a ** (1.0 / 3.0)
    return out


def numpy_is_libm(*names: str) -> bool:
    """Whether numpy's `names` (keys of FUNCTIONS) give libm's numbers bit for bit here."""
    x = np.random.default_rng(0).uniform(-700, 700, 1 << 14)
    got = _libm(x)
    order = list(FUNCTIONS)
    return all(np.array_equal(got[order.index(n)], FUNCTIONS[n](x)) for n in names)


def avx512_targets() -> list[str]:
    """numpy's AVX-512 dispatch targets this CPU enables (X86_V4 and the AVX512_* ones): what
    NPY_DISABLE_CPU_FEATURES turns off to give numpy's libm-equal loops back."""
    return [t for t in numpy_simd() if t == "X86_V4" or "512" in t]
