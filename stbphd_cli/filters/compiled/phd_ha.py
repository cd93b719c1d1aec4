"""PHD-HA (GM-PHD with Sage-Husa adaptation of R) as a compiled kernel over a chunk of trials
(compiled/__init__.py: the contract every chunk kernel follows).

`phd_ha_advance` moves trials b0 .. b1 - 1 through the T steps of their inputs
(phd_ha.PhdHa.reference_step, one step after the other): the GM-PHD prediction of
compiled/phd.py, then, if the F/T sample arrived, one Sage-Husa step of the trial's own R
from the heaviest predicted component and the observation nearest to it inside the gate,
    d_k = (1 - b) / (1 - b^(k+1)),   eps = z - H m,
    R_k = floor_proj[(1 - d_k) R_{k-1} + d_k (eps eps^T - H P H^T)],
and the GM-PHD update under R_k (phd_update); then prune/merge/cap (reduce_mixture). The
GM-PHD building blocks are compiled/phd.py's, so the mixture arithmetic is GM-PHD's bit for
bit; what is new here is the nearest-in-gate search, the Sage-Husa step and the projection
floor_proj onto the symmetric matrices with eigenvalues >= floor, by cyclic Jacobi rotations
(`psd_floor`: V diag(lam) V^T within 8 eps ||A|| of A, V orthogonal within 16 eps, the
projection within 32 eps ||A|| of numpy's eigh projection: tests/test_compiled_phd_ha.py).
`predict_mixture` and `write_estimates` are phd_advance's prediction and estimate written as
helpers (phd.py could call them too).

State per trial (PhdHaState, leading trial axis): the posterior mixture (J components,
heaviest first, at most cap = max_components: the same reduction as GM-PHD and the Python
oracle), the held control, the re-acquisition anchor, the adapted R (3, 3) and k, the number
of adaptation steps so far (steps whose F/T sample arrived).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters.compiled.algebra import (
    NOT_PD,
    SLOTS,
    chol,
    cog_structure,
    control,
    predict_one,
    process_noise,
)
from stbphd_cli.filters.compiled.phd import phd_update, reduce_mixture, write_estimates
from stbphd_cli.jit import inner, thread_clock

JACOBI_SWEEPS = 32  # never reached: cyclic Jacobi converges quadratically (<= 4 sweeps seen)
JACOBI_OFF = 1e-36  # stop when sum of squared off-diagonals <= this x ||A||_F^2 (1e-18 relative)


class PhdHaConstants(NamedTuple):
    """The constants of a PHD-HA stream (phd_ha.PhdHa; the GM-PHD's as in PhdConstants)."""

    kinematic: bool
    birth_cov: np.ndarray  # (6, 6)
    p_survival: float
    p_detect: float
    kappa: float
    birth_weight: float
    prune: float
    merge: float
    extract: float
    cap: int
    forgetting: float  # b of the Sage-Husa weights
    floor: float  # r_floor (m^2): the least eigenvalue of the adapted R
    gate: float  # chi-square gate on the squared Mahalanobis distance
    max_weight: bool  # extraction: the heaviest component always


class PhdHaState(NamedTuple):
    """Per trial (leading axis B): J (B,) components in use; w (B, C), m (B, C, 6), P (B, C,
    6, 6) the posterior mixture, C = cap + 1; last_u (B, 3) the held control; anchor (B, 6);
    R (B, 3, 3) the adapted observation covariance; k (B,) adaptation steps so far; status
    (B,) 0 or NOT_PD."""

    J: np.ndarray
    w: np.ndarray
    m: np.ndarray
    P: np.ndarray
    last_u: np.ndarray
    anchor: np.ndarray
    R: np.ndarray
    k: np.ndarray
    status: np.ndarray


def phd_ha_state(m0: np.ndarray, P0: np.ndarray, R0: np.ndarray, k: PhdHaConstants) -> PhdHaState:
    """The prior of B trials (phd_ha.PhdHa.init): one component of weight 1 at m0 (B, 6) with
    P0 (6, 6), the held control 0, the anchor m0, R = R0 (3, 3), k = 0."""
    B, C = m0.shape[0], k.cap + 1
    w, m, P = np.zeros((B, C)), np.zeros((B, C, 6)), np.zeros((B, C, 6, 6))
    w[:, 0], m[:, 0], P[:, 0] = 1.0, m0, P0
    return PhdHaState(
        np.ones(B, dtype=np.int64),
        w,
        m,
        P,
        np.zeros((B, 3)),
        np.array(m0, dtype=float),
        np.broadcast_to(R0, (B, 3, 3)).copy(),
        np.zeros(B, dtype=np.int64),
        np.zeros(B, dtype=np.int64),
    )


@inner
def jacobi3(A, V, lam):
    """Eigen-decomposition of the symmetric 3x3 A (overwritten) by cyclic Jacobi rotations
    (Golub & Van Loan, Matrix Computations, 4th ed., Alg. 8.5.2 with sym.schur2): A = V
    diag(lam) V^T, V orthogonal. Sweeps until the off-diagonal part is below 1e-18 ||A||_F."""
    for i in range(3):
        for c in range(3):
            V[i, c] = 1.0 if i == c else 0.0
    for _ in range(JACOBI_SWEEPS):
        off = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
        if off <= JACOBI_OFF * (A[0, 0] ** 2 + A[1, 1] ** 2 + A[2, 2] ** 2 + 2.0 * off):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq == 0.0:
                continue
            theta = (A[q, q] - A[p, p]) / (2.0 * apq)
            t = 1.0 / (abs(theta) + np.hypot(1.0, theta))
            if theta < 0.0:
                t = -t
            c = 1.0 / np.sqrt(1.0 + t * t)
            s = t * c
            r = 3 - p - q  # the third index
            A[p, p] -= t * apq
            A[q, q] += t * apq
            A[p, q] = 0.0
            A[q, p] = 0.0
            arp, arq = A[r, p], A[r, q]
            A[r, p] = c * arp - s * arq
            A[p, r] = A[r, p]
            A[r, q] = s * arp + c * arq
            A[q, r] = A[r, q]
            for i in range(3):
                vp, vq = V[i, p], V[i, q]
                V[i, p] = c * vp - s * vq
                V[i, q] = s * vp + c * vq
    for i in range(3):
        lam[i] = A[i, i]


@inner
def psd_floor(A, floor, out, V, lam):
    """phd_ha.psd_floor: out = V diag(max(lam, floor)) V^T for sym(A) = V diag(lam) V^T,
    the nearest symmetric matrix with eigenvalues >= floor (Frobenius norm); A (3, 3) is
    overwritten, V (3, 3) and lam (3,) scratch. The map is 1-Lipschitz in A, so the
    decomposition's rounding (a few eps ||A||) is the result's."""
    for i in range(3):
        for c in range(i + 1, 3):
            v = 0.5 * (A[i, c] + A[c, i])
            A[i, c] = v
            A[c, i] = v
    jacobi3(A, V, lam)
    for i in range(3):
        lam[i] = max(lam[i], floor)
    for i in range(3):
        for c in range(i, 3):
            acc = 0.0
            for q in range(3):
                acc += (V[i, q] * lam[q]) * V[c, q]
            out[i, c] = acc
            out[c, i] = acc


@inner
def sage_husa(pw, pm, pP, Jp, obs, Z0, Z1, R, n, k, T, y, A, V, lam):
    """phd_ha.PhdHa.adapt: one Sage-Husa step of R (3, 3, in place) from the heaviest of the
    Jp predicted components (pw, pm, pP) and the observation of obs[Z0:Z1] nearest to it in
    Mahalanobis distance under H P H^T + R, if that is inside the gate; n the steps adapted
    before (d = (1 - b) / (1 - b^(n+1))). T (3, 3, 3), y (3,), A, V (3, 3), lam (3,)
    scratch. Returns False if H P H^T + R is not positive definite."""
    I0, I1, I2, N3, N6 = SLOTS
    if Jp == 0 or Z1 == Z0:
        return True
    j = 0
    for i in range(1, Jp):
        if pw[i] > pw[j]:
            j = i
    for i in range(3):
        for c in range(3):
            T[0, i, c] = pP[j, i, c] + R[i, c]
    if not chol(T, I0, T, I1, N3):
        return False
    best, ibest = np.inf, -1
    for z in range(Z0, Z1):
        acc = 0.0  # |L^-1 (z - H m)|^2 by forward substitution
        for r in range(3):
            x = obs[z, r] - pm[j, r]
            for q in range(r):
                x -= T[1, r, q] * y[q]
            y[r] = x / T[1, r, r]
            acc += y[r] * y[r]
        if acc < best:
            best, ibest = acc, z
    if not best <= k.gate:
        return True
    b = k.forgetting
    d = (1.0 - b) / (1.0 - b ** float(n + 1))  # a float power: CPython's b ** (k + 1)
    for i in range(3):
        y[i] = obs[ibest, i] - pm[j, i]
    for i in range(3):
        for c in range(3):
            A[i, c] = (1.0 - d) * R[i, c] + d * (y[i] * y[c] - pP[j, i, c])
    psd_floor(A, k.floor, R, V, lam)
    return True


@inner
def predict_mixture(w, m, P, J, last_u, anchor, b_pos, b_vel, tau, Q, k, pw, pm, pP, Bu, W):
    """The GM-PHD prediction of compiled/phd.py's step (gm_phd.prediction_terms and
    gm_phd_predict): the anchor moved to the heaviest component, survivors p_S w_j
    N(F m_j + B u, F P_j F^T + Q[0]) into (pw, pm, pP), the re-acquisition birth N(anchor,
    P_b) appended while the total weight is below the extraction threshold. Returns the
    predicted count."""
    I0 = SLOTS[0]
    total = 0.0
    for j in range(J):
        total += w[j]
    if J > 0:
        for a in range(6):
            anchor[a] = m[0, a]
    control(last_u, b_pos, b_vel, Bu)
    for j in range(J):
        pw[j] = k.p_survival * w[j]
        predict_one(m, P, j, Q, I0, Bu, tau, pm, pP, j, W)
    if k.birth_weight > 0 and total < k.extract:
        pw[J] = k.birth_weight
        for a in range(6):
            pm[J, a] = anchor[a]
            for c in range(6):
                pP[J, a, c] = k.birth_cov[a, c]
        return J + 1
    return J


@njit(cache=True, nogil=True)
def phd_ha_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T = inp.avail.shape[1] steps of `inp` (ChunkInputs)
    from their state `st` (PhdHaState, updated in place), step t's outputs into row t of
    `out` (ChunkOutputs). Releases the GIL."""
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    Jp = k.cap + 1
    Q, Q_lost = np.empty((1, 6, 6)), np.empty((1, 6, 6))
    for b in range(b0, b1):
        if st.status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        T_steps = inp.avail.shape[1]
        m_max = 0
        for t in range(T_steps):
            m_max = max(m_max, inp.off[b, t + 1] - inp.off[b, t])
        Ju = Jp * (m_max + 1)
        w, m, P = st.w[b], st.m[b], st.P[b]  # the posterior (views of the state)
        pw, pm, pP = np.empty(Jp), np.empty((Jp, 6)), np.empty((Jp, 6, 6))  # the prediction
        uw, um, uP = np.empty(Ju), np.empty((Ju, 6)), np.empty((Ju, 6, 6))  # the update
        ow, om, oP = np.empty(Ju), np.empty((Ju, 6)), np.empty((Ju, 6, 6))  # merging
        L = np.empty((Ju, 6, 6))
        remaining, group = np.empty(Ju, dtype=np.bool_), np.empty(Ju, dtype=np.bool_)
        order = np.empty(Ju, dtype=np.int64)
        S_inv, K, ld, Pu = (
            np.empty((Jp, 3, 3)),
            np.empty((Jp, 6, 3)),
            np.empty(Jp),
            np.empty((Jp, 6, 6)),
        )
        num = np.empty(Jp)
        T, W, dv = np.empty((3, 3, 3)), np.empty((3, 6, 6)), np.empty((2, 6))
        y, Bu, lam = np.empty(3), np.empty(6), np.empty(3)
        A, V = np.empty((3, 3)), np.empty((3, 3))
        last_u, anchor, R = st.last_u[b], st.anchor[b], st.R[b]
        J = st.J[b]
        n = st.k[b]
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q_lost[0])
        for t in range(T_steps):
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            Jp_t = predict_mixture(
                w, m, P, J, last_u, anchor, b_pos, b_vel, tau, Q if have_u else Q_lost, k,
                pw, pm, pP, Bu, W,
            )  # fmt: skip
            if have_u:
                Z0, Z1 = inp.off[b, t], inp.off[b, t + 1]
                if not sage_husa(pw, pm, pP, Jp_t, inp.obs, Z0, Z1, R, n, k, T, y, A, V, lam):
                    st.status[b] = NOT_PD
                    break
                n += 1
                Ju_t, ok = phd_update(
                    Jp_t, Z0, Z1, inp.obs, R, k.p_detect, k.kappa, pw, pm, pP, uw, um, uP,
                    S_inv, K, ld, Pu, T, W, y, num,
                )  # fmt: skip
                if not ok:
                    st.status[b] = NOT_PD
                    break
                sw, sm, sP, n_src = uw, um, uP, Ju_t
            else:  # a lost step: the prediction is the posterior
                sw, sm, sP, n_src = pw, pm, pP, Jp_t
            J, ok = reduce_mixture(
                sw, sm, sP, n_src, k.prune, k.merge, k.cap, ow, om, oP, L, remaining, group, dv,
                order, w, m, P,
            )  # fmt: skip
            if not ok:
                st.status[b] = NOT_PD
                break
            write_estimates(
                w, m, P, J, k.extract, k.max_weight, out.est, out.n_est, out.est_cov, b, t
            )
        st.J[b] = J
        st.k[b] = n
        out.seconds[b] = thread_clock() - t_start
