"""Every random number of a run, from one counter-based generator (Philox4x32-10, Salmon,
Moraes, Dror & Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC 2011).

A number is a pure function of (seed, trial, stream, index): the key is the run's 64-bit seed,
the counter (index, stream, trial). So
- a trial's numbers do not depend on the chunk it runs in, the other trials, or the threads;
- every consumer of randomness (a world knob, a sensor's noise, the density field, a particle
  filter) reads its own `stream` (the STREAM table below: one name, one number, never reused),
  so turning one knob off leaves every other draw of the trial unchanged;
- draws for B trials at once are one compiled loop, not B generator calls.
Uniforms are 53-bit, u = (a 2^26 + b) 2^-53 from two 32-bit words (a >> 5, b >> 6); normals
come in pairs by Box-Muller (sqrt(-2 ln(1 - u1)) (cos, sin)(2 pi u2)); a rejection sampler
(gamma, Poisson) gives draw i the counter block i * ATTEMPTS + attempt.

    x = normal(seed, trials, stream("sensor.force"), (n, 3))    # (B, n, 3)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from stbphd_cli.jit import inner, on_threads

# Philox4x32 constants (Random123)
_M0, _M1 = np.uint64(0xD2511F53), np.uint64(0xCD9E8D57)
_W0, _W1 = np.uint64(0x9E3779B9), np.uint64(0xBB67AE85)
_LO = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
ATTEMPTS = 64  # counter blocks reserved per draw of a rejection sampler

# One number per consumer of randomness; append, never renumber or reuse (a new consumer
# gets a new number, and every existing draw stays what it was).
STREAM = {
    "meat.density": 1,
    "meat.claws": 2,
    "meat.shape": 3,
    "dynamics.disturbance": 4,
    "sensor.bias": 5,
    "sensor.force": 6,
    "sensor.torque": 7,
    "sensor.camera": 8,
    "sensor.detect": 9,
    "sensor.outlier": 10,
    "sensor.outlier_error": 11,
    "sensor.clutter_count": 12,
    "sensor.clutter": 13,
    "dropout": 14,
    "filter.prior": 15,
    "filter.particles": 16,
    "meat.composition": 17,
    "world.ft_gain": 18,
    "world.gripper": 19,
    "world.ft_noise": 20,
    "world.ft_drift": 21,
    "world.camera_noise": 22,
    "world.camera_t": 23,
    "world.camera_phase": 24,
    "world.detect": 25,
    "world.weighing": 26,
    "world.scale": 27,
    "world.volume": 28,
    "sensor.camera_prior": 29,
    "dynamics.disturbance_f": 30,
    "filter.smc.noise": 31,
    "filter.smc.birth": 32,
    "filter.smc.resample": 33,
    "filter.smc.reseed": 34,
    "filter.smc.roughen": 35,
}


def stream(name: str) -> int:
    """The stream number of a consumer (KeyError for an unknown name: add it to STREAM)."""
    return STREAM[name]


@inner
def philox(k0, k1, c0, c1, c2, c3):
    """Philox4x32-10 of the 128-bit counter (c0..c3) under the 64-bit key (k0, k1): four
    32-bit words (as uint64)."""
    for _ in range(10):
        p0 = _M0 * c0
        p1 = _M1 * c2
        c0, c1, c2, c3 = (p1 >> _S32) ^ c1 ^ k0, p1 & _LO, (p0 >> _S32) ^ c3 ^ k1, p0 & _LO
        k0 = (k0 + _W0) & _LO
        k1 = (k1 + _W1) & _LO
    return c0, c1, c2, c3


@inner
def _u53(a, b):
    return float((a >> np.uint64(5)) * np.uint64(67108864) + (b >> np.uint64(6))) * (
        1.0 / 9007199254740992.0
    )


@inner
def uniform_pair(k0, k1, trial, strm, block):
    """Two uniforms in [0, 1) of counter block `block` of (trial, stream)."""
    b = np.uint64(block)
    a0, a1, a2, a3 = philox(k0, k1, b & _LO, b >> _S32, np.uint64(strm), np.uint64(trial))
    return _u53(a0, a1), _u53(a2, a3)


@inner
def normal_pair(k0, k1, trial, strm, block):
    """Two independent standard normals (Box-Muller) of counter block `block`."""
    u1, u2 = uniform_pair(k0, k1, trial, strm, block)
    r = np.sqrt(-2.0 * np.log(1.0 - u1))
    return r * np.cos(2.0 * np.pi * u2), r * np.sin(2.0 * np.pi * u2)


@inner
def gamma_draw(k0, k1, trial, strm, i, shape):
    """Gamma(shape, 1) for shape >= 1 (Marsaglia & Tsang, ACM TOMS 26(3), 2000): draw i,
    attempt a in the blocks 2 (i * ATTEMPTS + a) (its normal) and + 1 (its uniform)."""
    d = shape - 1.0 / 3.0
    c = 1.0 / np.sqrt(9.0 * d)
    for a in range(ATTEMPTS):
        z, _ = normal_pair(k0, k1, trial, strm, 2 * (i * ATTEMPTS + a))
        u, _ = uniform_pair(k0, k1, trial, strm, 2 * (i * ATTEMPTS + a) + 1)
        v = 1.0 + c * z
        if v <= 0.0:
            continue
        v = v * v * v
        if np.log(u) < 0.5 * z * z + d - d * v + d * np.log(v):
            return d * v
    return d  # not reached in practice (acceptance >= 0.95 per attempt)


@inner
def poisson_draw(k0, k1, trial, strm, i, lam):
    """Poisson(lam): inversion (Knuth's product of uniforms in log space) for lam < 30, the
    transformed rejection PTRS of Hormann (1993) above; draw i, attempts in its blocks."""
    if lam <= 0.0:
        return 0
    if lam < 30.0:
        n, acc, limit, a = 0, 0.0, -lam, 0
        while True:
            # lam < 30 needs fewer than 2 ATTEMPTS uniforms but with negligible probability
            u, v = uniform_pair(k0, k1, trial, strm, i * ATTEMPTS + a // 2)
            x = u if a % 2 == 0 else v
            a += 1
            acc += np.log(1.0 - x)
            if acc < limit:
                return n
            n += 1
    slam = np.sqrt(lam)
    loglam = np.log(lam)
    b = 0.931 + 2.53 * slam
    aa = -0.059 + 0.02483 * b
    invalpha = 1.1239 + 1.1328 / (b - 3.4)
    vr = 0.9277 - 3.6224 / (b - 2)
    for a in range(ATTEMPTS):
        U, V = uniform_pair(k0, k1, trial, strm, i * ATTEMPTS + a)
        U -= 0.5
        us = 0.5 - abs(U)
        k = np.floor((2 * aa / us + b) * U + lam + 0.43)
        if us >= 0.07 and V <= vr:
            return int(k)
        if k < 0 or (us < 0.013 and V > us):
            continue
        lg = np.log(V) + np.log(invalpha) - np.log(aa / (us * us) + b)
        if lg <= -lam + k * loglam - math.lgamma(k + 1.0):
            return int(k)
    return int(lam)  # not reached in practice (acceptance ~0.9 per attempt)


def key(seed: int) -> tuple[np.uint64, np.uint64]:
    """The Philox key of a run's seed (0 <= seed < 2^64)."""
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed={seed}: must be in [0, 2^64)")
    return np.uint64(seed & 0xFFFFFFFF), np.uint64(seed >> 32)


@njit(cache=True, nogil=True)
def _fill(b0, b1, k0, k1, trials, strm, kind, param, out):
    """out[b] (flat) for trials b0 .. b1 - 1: kind 0 uniform, 1 normal, 2 gamma(param[b]),
    3 poisson(param[b]) (out float; counts exact)."""
    n = out.shape[1]
    for b in range(b0, b1):
        t = trials[b]
        if kind == 0 or kind == 1:
            for j in range(0, n, 2):
                if kind == 0:
                    x, y = uniform_pair(k0, k1, t, strm, j // 2)
                else:
                    x, y = normal_pair(k0, k1, t, strm, j // 2)
                out[b, j] = x
                if j + 1 < n:
                    out[b, j + 1] = y
        else:
            for j in range(n):
                if kind == 2:
                    out[b, j] = gamma_draw(k0, k1, t, strm, j, param[b])
                else:
                    out[b, j] = poisson_draw(k0, k1, t, strm, j, param[b])


@njit(cache=True, nogil=True)
def _bits(k0, k1, trials, strm, out):
    zero = np.uint64(0)
    for b in range(trials.size):
        a0, a1, _, _ = philox(k0, k1, zero, zero, np.uint64(strm), np.uint64(trials[b]))
        out[b] = (a0 << _S32) | a1


def bits64(seed: int, trials, name: str) -> np.ndarray:
    """One uniformly random 64-bit word (B,) uint64 per trial of stream `name` (a seed of
    the trial's own, e.g. a particle filter's key)."""
    trials = np.ascontiguousarray(trials, dtype=np.int64)
    out = np.empty(trials.size, dtype=np.uint64)
    k0, k1 = key(seed)
    _bits(k0, k1, trials, np.int64(stream(name)), out)
    return out


def _draw(seed, trials, name, shape, kind, param=None) -> np.ndarray:
    trials = np.ascontiguousarray(trials, dtype=np.int64)
    if trials.size and (trials.min() < 0 or trials.max() >= 2**32):
        raise ValueError("trial numbers must lie in [0, 2^32)")
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    n = int(np.prod(shape)) if shape else 1
    out = np.empty((trials.size, n))
    p = np.zeros(trials.size) if param is None else np.broadcast_to(param, trials.size) + 0.0
    k0, k1 = key(seed)
    on_threads(_fill, trials.size, k0, k1, trials, np.int64(stream(name)), kind, p, out)
    return out.reshape((trials.size, *shape))


def uniform(seed: int, trials, name: str, shape=()) -> np.ndarray:
    """U[0, 1) draws (B, *shape) of stream `name` for the trials (B,)."""
    return _draw(seed, trials, name, shape, 0)


def normal(seed: int, trials, name: str, shape=()) -> np.ndarray:
    """Standard normal draws (B, *shape) of stream `name` for the trials (B,)."""
    return _draw(seed, trials, name, shape, 1)


def gamma(seed: int, trials, name: str, shape_param, shape=()) -> np.ndarray:
    """Gamma(k, 1) draws (B, *shape), k = shape_param >= 1 (a number or one per trial)."""
    return _draw(seed, trials, name, shape, 2, shape_param)


def poisson(seed: int, trials, name: str, lam, shape=()) -> np.ndarray:
    """Poisson(lam) counts (B, *shape) as int64, lam a number or one per trial."""
    return _draw(seed, trials, name, shape, 3, lam).astype(np.int64)
