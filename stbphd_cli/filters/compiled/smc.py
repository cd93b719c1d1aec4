"""The particle (SMC) PHD filter as a compiled kernel over a chunk of trials (compiled/
__init__.py: the contract every chunk kernel follows); smc_phd.SmcPhd.reference_step is its
readable numpy oracle, step for step the same recursion:

  predict   x_i <- F x_i + B u + sqrt(q) G n_i,  n_i ~ N(0, I_3)   (Q = q G G^T has rank 3;
            a lost step holds u and uses q + q_miss), w_i <- p_S w_i
  birth     while the mass is below the extraction threshold and the cloud has room:
            birth_particles of weight w_b / n_b around the step's observations
            ([z, v_anchor], factor L_zbirth) or, without any, around the anchor (L_birth)
  update    w_i <- w_i [(1 - p_D) + p_D sum_z g(z | x_i) / (kappa + p_D sum_j g(z | x_j) w_j)]
  resample  to N_t = particles * clip(rint(mass), 1, max_targets) particles of weight
            mass / N_t: Gaussian re-seeding from the cloud's weighted moments if the effective
            sample size 1 / sum wn^2 < reseed_ess N_t, else systematic (O(N + N_t)), roughened
            by sqrt(q) G n if at most 6 distinct particles survive
  estimate  the weighted mean and position covariance if the mass exceeds the threshold

Capacity: a trial holds C = particles * max_targets + birth_particles particles; a step adds
its birth only if they fit (n + birth_particles <= C), which matters only in an outage with
the mass below the threshold (no resampling there, so births would pile up).

Randomness (draws.py, Philox4x32-10): the key is the trial's seed inp.seeds[b], the counter
(block, stream, 0) with the stream filter.smc.<use> (noise, birth, resample, reseed,
roughen) and block = step * 2^32 + j. The j-th normal of a use at a step is the ziggurat of
64-bit word j % 2 of block j // 2 (its rare retries in the counter's fourth word): particle
i's 3 noise normals are 3 i .. 3 i + 2, a 6-vector's 6 i .. 6 i + 5; the prior cloud is the
reseed stream at step 0; the resampling offset is slot 0 of block 0. So a trial's numbers
are a function of its seed and its step count alone, and `smc_normals` / `smc_uniform` give
the oracle the very numbers the kernel draws.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.draws import STREAM, _u53, key, philox, uniform_pair
from stbphd_cli.filters.compiled.algebra import cog_structure, control
from stbphd_cli.jit import inner, on_threads, pairwise_sum, thread_clock

STEP = 4294967296  # 2^32 counter blocks a step
NOISE, BIRTH, RESAMPLE, RESEED, ROUGHEN = (
    np.int64(STREAM[f"filter.smc.{use}"])
    for use in ("noise", "birth", "resample", "reseed", "roughen")
)
PSD_TOL = 1e-12  # psd_chol: a pivot at most this fraction of its diagonal is a null direction
DISTINCT_MIN = 6  # roughen when at most this many distinct particles survive resampling


class SmcConstants(NamedTuple):
    """The constants of an SMC-PHD stream (smc_phd.SmcPhd)."""

    kinematic: bool  # B = 0: the force does not drive the prediction
    R_inv: np.ndarray  # (3, 3)
    log_norm: float  # -ln sqrt det(2 pi R)
    L_birth: np.ndarray  # (6, 6) lower factor of P_b
    L_zbirth: np.ndarray  # (6, 6) lower factor of diag(R, P_b,vel)
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    particles: int
    birth_particles: int
    max_targets: int
    reseed_ess: float
    extract: float
    max_weight: bool  # extraction: the cloud's mean whenever it has mass (one cut is held)


class SmcState(NamedTuple):
    """Per trial (leading axis B): n (B,) particles in use; X (B, C, 6) and w (B, C) the cloud,
    C = capacity(k); last_u (B, 3) the held control; anchor (B, 6) the last estimate; k (B,)
    the steps taken (the draws' step index); status (B,) always 0 (no factorisation fails)."""

    n: np.ndarray
    X: np.ndarray
    w: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    k: np.ndarray
    status: np.ndarray


def capacity(k: SmcConstants) -> int:
    """C: the most particles a trial holds (module docstring)."""
    return k.particles * k.max_targets + k.birth_particles


def empty_state(B: int, k: SmcConstants) -> SmcState:
    """B trials with no particles yet (capacity(k) each), the held control 0."""
    C = capacity(k)
    z = np.zeros(B, dtype=np.int64)
    return SmcState(
        z.copy(), np.zeros((B, C, 6)), np.zeros((B, C)), np.zeros((B, 3)), np.zeros((B, 6)),
        z.copy(), z.copy(),
    )  # fmt: skip


def smc_state(m0: np.ndarray, P0: np.ndarray, seeds: np.ndarray, k: SmcConstants) -> SmcState:
    """The prior of B trials (smc_phd.SmcPhd.reference_init): `particles` draws from N(m0[b]
    (6,), P0 (6, 6)) each, of weight 1 / particles, the normals of trial b's reseed stream at
    step 0; the held control 0, the anchor m0."""
    st, N = empty_state(m0.shape[0], k), k.particles
    m0 = np.ascontiguousarray(m0, dtype=float)
    seeds = np.ascontiguousarray(seeds, dtype=np.uint64)
    on_threads(_prior, m0.shape[0], seeds, m0, psd_factor(np.asarray(P0, dtype=float)), N, st.X)
    st.w[:, :N] = 1.0 / N
    st.n[:] = N
    st.anchor[:] = m0
    return st


@njit(cache=True, nogil=True)
def _prior(b0, b1, seeds, m0, L0, N, X):
    nz = np.empty(6)
    for b in range(b0, b1):
        k0, k1 = split(seeds[b])
        gaussian_cloud(X[b], N, m0[b], L0, k0, k1, RESEED, 0, nz)


# --- the draws -----------------------------------------------------------------------------


def ziggurat_tables(layers: int = 256, r: float = 3.6541528853610088):
    """Marsaglia & Tsang's ziggurat (J. Stat. Softw. 5(8), 2000) for N(0, 1) with 52-bit
    magnitudes, as numpy's random_standard_normal lays it out: layer edges x_255 = r > ... >
    x_1 > x_0 = 0 of equal area v = r f(r) + int_r^inf f (the base strip holds the tail), f(x)
    = exp(-x^2 / 2); K[i] = 2^52 x_{i-1} / x_i (K[0] = 2^52 r / (v / f(r))), W[i] = x_i / 2^52
    (W[0] = v / f(r) / 2^52), F[i] = f(x_i). (Equal to numpy's tables to ~1e-14.)"""
    f = lambda x: math.exp(-0.5 * x * x)  # noqa: E731
    v = r * f(r) + math.sqrt(math.pi / 2) * math.erfc(r / math.sqrt(2))
    x = np.zeros(layers)
    x[-1] = r
    for i in range(layers - 2, 0, -1):
        x[i] = math.sqrt(-2.0 * math.log(v / x[i + 1] + f(x[i + 1])))
    m, q = 2.0**52, v / f(r)
    K = np.zeros(layers, dtype=np.uint64)
    K[0] = np.uint64(r / q * m)
    K[2:] = [np.uint64(x[i - 1] / x[i] * m) for i in range(2, layers)]
    W = x / m
    W[0] = q / m
    F = np.array([f(xi) for xi in x])
    return K, W, F, r


ZIG_K, ZIG_W, ZIG_F, ZIG_R = ziggurat_tables()
_LO, _S32, _M52 = np.uint64(0xFFFFFFFF), np.uint64(32), np.uint64(0x000FFFFFFFFFFFFF)


@inner
def word(k0, k1, strm, block, slot, attempt):
    """64-bit word `slot` (0: words 0, 1; 1: words 2, 3) of Philox counter (block, stream,
    attempt): attempt 0 is a normal's own draw, 1, 2, ... its retries (the counter's fourth
    word, draws.py's trial word, is always 0 otherwise in these streams)."""
    b = np.uint64(block)
    a0, a1, a2, a3 = philox(k0, k1, b & _LO, b >> _S32, np.uint64(strm), np.uint64(attempt))
    return ((a0 << _S32) | a1) if slot == 0 else ((a2 << _S32) | a3)


@inner
def unit(r):
    """A uniform in [0, 1) from a 64-bit word, as draws._u53 makes one from two 32-bit."""
    return _u53(r >> _S32, r & _LO)


@inner
def ziggurat(k0, k1, strm, block, slot, r):
    """N(0, 1) from the 64-bit word r (word `slot` of the counter block), numpy's ziggurat:
    8 bits pick the layer, 1 the sign, 52 the magnitude; inside the layer's rectangle (99 %)
    that is the draw, else ziggurat_edge."""
    idx = r & np.uint64(0xFF)
    rabs = (r >> np.uint64(9)) & _M52
    if rabs < ZIG_K[idx]:
        x = float(rabs) * ZIG_W[idx]
        return -x if (r >> np.uint64(8)) & np.uint64(1) else x
    return ziggurat_edge(k0, k1, strm, block, slot, r)


@inner
def ziggurat_edge(k0, k1, strm, block, slot, r):
    """ziggurat's rare rest (kept out of its fast path): the wedge test or, in the base
    strip, Marsaglia's tail beyond r, with the words of the retries (attempt 1, 2, ...) in
    turn, and a fresh start if rejected."""
    attempt = 0
    while True:
        idx = r & np.uint64(0xFF)
        negative = (r >> np.uint64(8)) & np.uint64(1)
        rabs = (r >> np.uint64(9)) & _M52
        x = float(rabs) * ZIG_W[idx]
        if negative:
            x = -x
        if rabs < ZIG_K[idx]:
            return x
        if idx == 0:  # the tail beyond r: x = r + e / r, accepted if 2 e' > (e / r)^2
            while True:
                xx = -np.log1p(-unit(word(k0, k1, strm, block, slot, attempt + 1))) / ZIG_R
                yy = -np.log1p(-unit(word(k0, k1, strm, block, slot, attempt + 2)))
                attempt += 2
                if yy + yy > xx * xx:
                    return -(ZIG_R + xx) if negative else ZIG_R + xx
        attempt += 1
        u = unit(word(k0, k1, strm, block, slot, attempt))
        if (ZIG_F[idx - 1] - ZIG_F[idx]) * u + ZIG_F[idx] < np.exp(-0.5 * x * x):
            return x
        attempt += 1
        r = word(k0, k1, strm, block, slot, attempt)


@inner
def normal_pair(k0, k1, strm, block):
    """The two normals of a counter block: the ziggurat of its two 64-bit words (about twice
    as fast as draws.normal_pair's Box-Muller log, sqrt and sincos, the kernel's main cost);
    both inside their rectangles (98 %) in one test."""
    b = np.uint64(block)
    a0, a1, a2, a3 = philox(k0, k1, b & _LO, b >> _S32, np.uint64(strm), np.uint64(0))
    r, s = (a0 << _S32) | a1, (a2 << _S32) | a3
    i, j = r & np.uint64(0xFF), s & np.uint64(0xFF)
    ra, sa = (r >> np.uint64(9)) & _M52, (s >> np.uint64(9)) & _M52
    if ra < ZIG_K[i] and sa < ZIG_K[j]:
        x, y = float(ra) * ZIG_W[i], float(sa) * ZIG_W[j]
        x = -x if (r >> np.uint64(8)) & np.uint64(1) else x
        return x, (-y if (s >> np.uint64(8)) & np.uint64(1) else y)
    return ziggurat(k0, k1, strm, block, 0, r), ziggurat(k0, k1, strm, block, 1, s)


@inner
def split(seed):
    """The Philox key (k0, k1) of a uint64 seed (draws.key)."""
    return seed & np.uint64(0xFFFFFFFF), seed >> np.uint64(32)


@inner
def six_normals(k0, k1, strm, base, i, nz):
    """nz[:6] = normals 6 i .. 6 i + 5 of the stream at the step whose first block is base."""
    for j in range(3):
        a, c = normal_pair(k0, k1, strm, base + 3 * i + j)
        nz[2 * j] = a
        nz[2 * j + 1] = c


@inner
def pair_normals(k0, k1, strm, base, p, both, nz):
    """The 3-normals of particles 2 p (nz[:3]) and, if both, 2 p + 1 (nz[3:]): normals 6 p ..
    6 p + 5, blocks 3 p .. 3 p + 2 (the last not drawn for a lone particle)."""
    a, c = normal_pair(k0, k1, strm, base + 3 * p)
    nz[0] = a
    nz[1] = c
    a, c = normal_pair(k0, k1, strm, base + 3 * p + 1)
    nz[2] = a
    nz[3] = c
    if both:
        a, c = normal_pair(k0, k1, strm, base + 3 * p + 2)
        nz[4] = a
        nz[5] = c


@njit(cache=True)
def _normals(k0, k1, strm, step, out):
    base = step * STEP
    for j in range(0, out.shape[0], 2):
        a, c = normal_pair(k0, k1, strm, base + j // 2)
        out[j] = a
        if j + 1 < out.shape[0]:
            out[j + 1] = c


@njit(cache=True)
def _uniform(k0, k1, strm, step):
    return uniform_pair(k0, k1, 0, strm, step * STEP)[0]


def smc_normals(seed: int, use: str, step: int, n: int) -> np.ndarray:
    """The first n normals (n,) the kernel draws for `use` (noise, birth, reseed, roughen) at
    step `step` of the trial with this seed (module docstring: the layout)."""
    out = np.empty(n)
    _normals(*key(seed), np.int64(STREAM[f"filter.smc.{use}"]), np.int64(step), out)
    return out


def smc_uniform(seed: int, step: int) -> float:
    """The systematic resampling offset u0 in [0, 1) of step `step`."""
    return float(_uniform(*key(seed), RESAMPLE, np.int64(step)))


# --- the algebra -------------------------------------------------------------------------


@inner
def psd_chol(A, L):
    """L (n, n) lower with L L^T = A for a symmetric positive semi-definite A (its lower
    triangle read): Cholesky in which a pivot at most PSD_TOL of its diagonal (a direction A
    does not span, up to rounding) leaves its column zero, so it never fails."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            L[i, j] = 0.0
    for j in range(n):
        d = A[j, j]
        for q in range(j):
            d -= L[j, q] * L[j, q]
        if d <= PSD_TOL * A[j, j] or d <= 0.0:
            continue
        r = np.sqrt(d)
        L[j, j] = r
        for i in range(j + 1, n):
            s = A[i, j]
            for q in range(j):
                s -= L[i, q] * L[j, q]
            L[i, j] = s / r


@njit(cache=True)
def psd_factor(A: np.ndarray) -> np.ndarray:
    """psd_chol(A) as a new array (the oracle's and the prior's factor)."""
    L = np.empty(A.shape)
    psd_chol(A, L)
    return L


@inner
def gaussian_cloud(X, n, mean, L, k0, k1, strm, base, nz):
    """X[:n] = mean + L nz_i (nz_i normals 6 i .. 6 i + 5 of the stream)."""
    for i in range(n):
        six_normals(k0, k1, strm, base, i, nz)
        for a in range(6):
            acc = 0.0
            for c in range(a + 1):
                acc += L[a, c] * nz[c]
            X[i, a] = mean[a] + acc


@inner
def moments(X, w, n, mass, mean, C, dim):
    """mean (6,) = sum_i wn_i x_i, wn = w / mass, and C[:dim, :dim] = sum_i wn_i d_i d_i^T,
    d = x - mean (two passes: the spread is small against the position)."""
    for a in range(6):
        mean[a] = 0.0
    for i in range(n):
        wn = w[i] / mass
        for a in range(6):
            mean[a] += wn * X[i, a]
    for a in range(dim):
        for c in range(dim):
            C[a, c] = 0.0
    for i in range(n):
        wn = w[i] / mass
        for a in range(dim):
            da = (X[i, a] - mean[a]) * wn
            for c in range(a, dim):
                C[a, c] += da * (X[i, c] - mean[c])
    for a in range(dim):
        for c in range(a + 1, dim):
            C[c, a] = C[a, c]


# --- the recursion -----------------------------------------------------------------------


@inner
def move(X, D, i, nz, o, Bu, tau, cp, cv):
    """D[i] = F X[i] + B u + (cp, cv) nz[o : o + 3] (D may be X)."""
    for a in range(3):
        x, v = X[i, a], X[i, a + 3]
        D[i, a] = ((x + tau * v) + Bu[a]) + cp * nz[o + a]
        D[i, a + 3] = (v + Bu[a + 3]) + cv * nz[o + a]


@inner
def predict(X, w, n, D, k0, k1, base, Bu, tau, cp, cv, p_s, nz):
    """D[:n] = the prediction of X[:n] with the noise stream's normals, w[:n] *= p_S."""
    for p in range((n + 1) // 2):
        both = 2 * p + 1 < n
        pair_normals(k0, k1, NOISE, base, p, both, nz)
        move(X, D, 2 * p, nz, 0, Bu, tau, cp, cv)
        if both:
            move(X, D, 2 * p + 1, nz, 3, Bu, tau, cp, cv)
    for i in range(n):
        w[i] = p_s * w[i]


@inner
def roughen(X, n, cp, cv, k0, k1, base, nz):
    """X[:n] += (cp, cv) nz_i with the roughen stream's 3-normals."""
    for p in range((n + 1) // 2):
        both = 2 * p + 1 < n
        pair_normals(k0, k1, ROUGHEN, base, p, both, nz)
        for r in range(2 if both else 1):
            i = 2 * p + r
            for a in range(3):
                X[i, a] = X[i, a] + cp * nz[3 * r + a]
                X[i, a + 3] = X[i, a + 3] + cv * nz[3 * r + a]


@inner
def birth(X, w, n0, nb, obs, z0, M, anchor, k, k0, k1, base, centre, nz):
    """X[n0 : n0 + nb], w: the re-acquisition particles, around the observations obs[z0 :
    z0 + M] in turn with the anchor's velocity (M > 0), else around the anchor."""
    L = k.L_zbirth if M > 0 else k.L_birth
    wb = k.birth_weight / nb
    for a in range(6):
        centre[a] = anchor[a]
    for i in range(nb):
        if M > 0:
            for a in range(3):
                centre[a] = obs[z0 + i % M, a]
        six_normals(k0, k1, BIRTH, base, i, nz)
        for a in range(6):
            acc = 0.0
            for c in range(a + 1):
                acc += L[a, c] * nz[c]
            X[n0 + i, a] = centre[a] + acc
        w[n0 + i] = wb


@inner
def update(X, w, n, obs, z0, M, k, g, den):
    """The PHD update of w[:n] with the observations obs[z0 : z0 + M]; g (M, C), den (M,)
    scratch. (Divisions, not products by reciprocals, here and below: a denominator may be
    subnormal, and its reciprocal inf.)"""
    Ri = k.R_inv
    r00, r11, r22 = Ri[0, 0], Ri[1, 1], Ri[2, 2]
    r01, r02, r12 = Ri[0, 1] + Ri[1, 0], Ri[0, 2] + Ri[2, 0], Ri[1, 2] + Ri[2, 1]
    for m in range(M):
        z_0, z_1, z_2 = obs[z0 + m, 0], obs[z0 + m, 1], obs[z0 + m, 2]
        acc = 0.0
        for i in range(n):
            y0, y1, y2 = z_0 - X[i, 0], z_1 - X[i, 1], z_2 - X[i, 2]
            d2 = (r00 * y0 * y0 + r11 * y1 * y1 + r22 * y2 * y2) + (
                r01 * y0 * y1 + r02 * y0 * y2 + r12 * y1 * y2
            )
            gi = np.exp(k.log_norm - 0.5 * d2)
            g[m, i] = gi
            acc += gi * w[i]
        den[m] = k.kappa + k.p_detect * acc
    for i in range(n):
        s = 0.0
        for m in range(M):
            if den[m] > 0:
                s += g[m, i] / den[m]
        w[i] = w[i] * ((1.0 - k.p_detect) + k.p_detect * s)


@inner
def systematic(Y, w, N, mass, nt, u0, X):
    """X[:nt] = Y[idx]: idx_i the first j with c_j >= (u0 + i) / nt, c the cumulative sum of
    w[:N] / mass with c_{N-1} = 1 (smc_phd.systematic_resample), in one merge pass. Returns
    the number of distinct indices."""
    j = 0
    c = 1.0 if N == 1 else w[0] / mass
    distinct, prev = 0, -1
    for i in range(nt):
        v = (u0 + i) / nt
        while c < v:
            j += 1
            c = 1.0 if j == N - 1 else c + w[j] / mass
        if j != prev:
            distinct += 1
            prev = j
        for a in range(6):
            X[i, a] = Y[j, a]
    return distinct


@njit(cache=True, nogil=True)
def smc_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T = inp.avail.shape[1] steps of `inp` (ChunkInputs)
    from their state `st` (SmcState, updated in place), step t's outputs into row t of `out`
    (ChunkOutputs; one estimate at most). Releases the GIL."""
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    C, T_steps, nb = st.X.shape[1], inp.avail.shape[1], k.birth_particles
    m_max = 1
    for b in range(b0, b1):
        for t in range(T_steps):
            m_max = max(m_max, inp.off[b, t + 1] - inp.off[b, t])
    Y = np.empty((C, 6))  # the prediction of a step with data (resampling gathers it into X)
    g, den = np.empty((m_max, C)), np.empty(m_max)
    nz, centre, Bu, mean = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    Cv, L = np.empty((6, 6)), np.empty((6, 6))
    for b in range(b0, b1):
        if st.status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        X, w, last_u, anchor = st.X[b], st.w[b], st.last_u[b], st.anchor[b]
        k0, k1 = split(inp.seeds[b])
        sd = np.sqrt(inp.noise[b, 0])
        sd_lost = np.sqrt(inp.noise[b, 0] + inp.noise[b, 1])
        n, step = st.n[b], st.k[b]
        for t in range(T_steps):
            step += 1
            base = step * STEP
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            control(last_u, b_pos, b_vel, Bu)
            s = sd if have_u else sd_lost
            D = Y if have_u else X
            predict(X, w, n, D, k0, k1, base, Bu, tau, s * g_pos, s * g_vel, k.p_survival, nz)
            z0 = inp.off[b, t]
            M = inp.off[b, t + 1] - z0 if have_u else 0
            mass = pairwise_sum(w, 0, n)
            if k.birth_weight > 0 and mass < k.extract and n + nb <= C:
                birth(D, w, n, nb, inp.obs, z0, M, anchor, k, k0, k1, base, centre, nz)
                n += nb
            if have_u:
                update(Y, w, n, inp.obs, z0, M, k, g, den)
                mass = pairwise_sum(w, 0, n)
                if mass > 0:
                    nt = k.particles * max(1, int(min(np.rint(mass), float(k.max_targets))))
                    s2 = 0.0
                    for i in range(n):
                        wn = w[i] / mass
                        s2 += wn * wn
                    if 1.0 / s2 < k.reseed_ess * nt:  # Gaussian re-seeding
                        moments(Y, w, n, mass, mean, Cv, 6)
                        psd_chol(Cv, L)
                        gaussian_cloud(X, nt, mean, L, k0, k1, RESEED, base, nz)
                    else:
                        u0, _ = uniform_pair(k0, k1, 0, RESAMPLE, base)
                        if systematic(Y, w, n, mass, nt, u0, X) <= DISTINCT_MIN:
                            roughen(X, nt, sd * g_pos, sd * g_vel, k0, k1, base, nz)
                    wt = (1.0 / nt) * mass
                    for i in range(nt):
                        w[i] = wt
                    n = nt
                else:  # nothing left to resample: the prediction stays
                    for i in range(n):
                        for a in range(6):
                            X[i, a] = Y[i, a]
            mass = pairwise_sum(w, 0, n)
            if (k.max_weight and mass > 0) or mass > k.extract:
                moments(X, w, n, mass, mean, Cv, 3)
                for a in range(6):
                    anchor[a] = mean[a]
                for a in range(3):
                    out.est[b, t, 0, a] = mean[a]
                    for c in range(3):
                        out.est_cov[b, t, a, c] = Cv[a, c]
                out.n_est[b, t] = 1
        st.n[b] = n
        st.k[b] = step
        out.seconds[b] = thread_clock() - t_start
