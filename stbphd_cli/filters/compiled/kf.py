"""The single-Gaussian filters as compiled kernels over a chunk of trials: the Kalman filter
(`kf`) and the physics-only dead reckoning (`starting_point`: the prediction alone), the
contract of compiled/__init__.py.

`kf_advance` moves trials b0 .. b1 - 1 through the T steps of their inputs
(kalman.SingleGaussian.step): predict with the control (held over a lost step, with the
lost step's noise), then, if the F/T sample arrived, the update with the observation nearest
in Mahalanobis distance inside the chi-square gate (Joseph form). State per trial (KfState):
the Gaussian N(m, P) and the held control.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from stbphd_cli.filters.compiled.algebra import (
    NOT_PD,
    SLOTS,
    cog_structure,
    control,
    copy_component,
    gain,
    joseph,
    predict_one,
    process_noise,
    quad3,
)
from stbphd_cli.jit import thread_clock


class KfConstants(NamedTuple):
    """The constants of a Kalman (update True) or dead-reckoning (update False) stream."""

    kinematic: bool
    R: np.ndarray  # (3, 3)
    gate: float  # chi-square gate on the squared Mahalanobis distance
    update: bool


class KfState(NamedTuple):
    """Per trial (leading axis B): m (B, 6), P (B, 6, 6), last_u (B, 3) the held control,
    status (B,) 0 or NOT_PD."""

    m: np.ndarray
    P: np.ndarray
    last_u: np.ndarray
    status: np.ndarray


def kf_state(m0: np.ndarray, P0: np.ndarray) -> KfState:
    """The prior N(m0 (B, 6), P0 (6, 6)) of B trials; the held control 0."""
    B = m0.shape[0]
    return KfState(
        np.array(m0, dtype=float),
        np.broadcast_to(P0, (B, 6, 6)).copy(),
        np.zeros((B, 3)),
        np.zeros(B, dtype=np.int64),
    )


@njit(cache=True, nogil=True)
def kf_advance(b0, b1, tau, st, inp, k, out):
    """Trials b0 .. b1 - 1 through the T steps of `inp` from their state `st` (updated in
    place), step t's outputs into row t of `out` (one estimate a step). Releases the GIL."""
    I0, I1, I2, N3, N6 = SLOTS
    b_pos, b_vel, g_pos, g_vel = cog_structure(tau, k.kinematic)
    Q, Q_lost = np.empty((1, 6, 6)), np.empty((1, 6, 6))
    for b in range(b0, b1):
        if st.status[b]:
            continue
        t_start = thread_clock()  # the trial's own CPU time (out.seconds)
        m, P = np.empty((2, 6)), np.empty((2, 6, 6))  # slot 0 the state, slot 1 the new one
        for a in range(6):
            m[0, a] = st.m[b, a]
            for c in range(6):
                P[0, a, c] = st.P[b, a, c]
        last_u, Bu = st.last_u[b], np.empty(6)
        S_inv, K, T, W, y = (
            np.empty((1, 3, 3)),
            np.empty((1, 6, 3)),
            np.empty((3, 3, 3)),
            np.empty((3, 6, 6)),
            np.empty(3),
        )
        process_noise(inp.noise[b, 0], inp.noise[b, 1], g_pos, g_vel, Q[0], Q_lost[0])
        obs, off = inp.obs, inp.off
        for t in range(inp.avail.shape[1]):
            have_u = inp.avail[b, t]
            if have_u:
                for i in range(3):
                    last_u[i] = inp.u[b, t, i]
            control(last_u, b_pos, b_vel, Bu)
            predict_one(m, P, I0, Q if have_u else Q_lost, I0, Bu, tau, m, P, I1, W)
            copy_component(m, P, I1, m, P, I0)
            if have_u and k.update and off[b, t + 1] > off[b, t]:
                _, ok = gain(P, I0, k.R, S_inv, K, I0, T)
                if not ok:
                    st.status[b] = NOT_PD
                    break
                best, ibest = np.inf, -1
                for i in range(off[b, t], off[b, t + 1]):
                    for q in range(3):
                        y[q] = obs[i, q] - m[0, q]
                    d2 = quad3(y, S_inv, I0)
                    if d2 < best:
                        best, ibest = d2, i
                if best <= k.gate:
                    for q in range(3):
                        y[q] = obs[ibest, q] - m[0, q]
                    for a in range(6):
                        acc = 0.0
                        for q in range(3):
                            acc += K[0, a, q] * y[q]
                        m[1, a] = m[0, a] + acc
                    joseph(P, I0, K, I0, k.R, P, I1, W)
                    copy_component(m, P, I1, m, P, I0)
            for q in range(3):
                out.est[b, t, 0, q] = m[0, q]
                for c in range(3):
                    out.est_cov[b, t, q, c] = P[0, q, c]
            out.n_est[b, t] = 1
        for a in range(6):
            st.m[b, a] = m[0, a]
            for c in range(6):
                st.P[b, a, c] = P[0, a, c]
        out.seconds[b] = thread_clock() - t_start
