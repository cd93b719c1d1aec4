"""The Tracker's one compiled call per update: the glue a node needs (the wrench from the
sensor frame to the world, the control input, the observation), the filter's own chunk kernel
over one step of the update's tau (compiled/__init__.py: the contract), and the estimate read
off the state -- one call that releases the GIL, so the per-update Python is a few attribute
loads and no array is allocated outside the kernel.

The glue (the recordings' conventions, recordings/orientation.py: wrench_in_world):
    R_ws = R(q / |q|)               the sensor's orientation in the world (qx, qy, qz, qw), or
                                    the fixed one of the glue constants without a pose
    F_w  = R_ws (s F_s - b_F)       wrench_frame sensor: s = force_sign, b_F the sensor-frame bias
    F_w  = s F - R_ws b_F           wrench_frame world
    u    = F_w / M + g              (paper Section 3.1; streams.control_input)
An update without a (finite) force but with a camera frame holds the last control and adds
the lost step's inflation to its prediction (noise [q + q_miss, q_miss]: Q + Q_miss) before
the frame updates it; without either it is a lost step (the kernel's own: held control,
Q + Q_miss, no update). An update without a camera frame runs with the filter's constants
for p_D = 0 (Tracker: no frame is no detection test, not a missed detection).

Glue constants g (GLUE,): mass M (kg), gravity (3), force_sign, b_F (3), wrench_frame (0
sensor, 1 world), the fixed R_ws (9, row-major), q, q_miss. The result res (RES,): position
(3), velocity (3), covariance (36, row-major [r, v]), reference (3), kl, fired, n_est, valid,
force used -- NaN where a filter has none.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.experimental import structref

from stbphd_cli.filters.compiled.kf import kf_advance
from stbphd_cli.filters.compiled.lmb import lmb_advance
from stbphd_cli.filters.compiled.phd import phd_advance
from stbphd_cli.filters.compiled.phd_ha import phd_ha_advance
from stbphd_cli.filters.compiled.smc import moments, smc_advance
from stbphd_cli.filters.compiled.tpmbm import tpmbm_advance
from stbphd_cli.filters.compiled.ukf import ukf_advance
from stbphd_cli.jit import inner, pairwise_sum

GLUE = 20
RES = 50
UNIT_TOL = 1e-3  # |q| may differ from 1 by this much (recordings/orientation.py's tolerance)
UNIT2 = ((1.0 - UNIT_TOL) ** 2, (1.0 + UNIT_TOL) ** 2)  # the bounds of |q|^2
POS, VEL, COV, REF, KL, FIRED, N_EST, VALID, USED = 0, 3, 6, 42, 45, 46, 47, 48, 49


@inner
def load_step(last_u, inp, out, g, fx, fy, fz, have_f, qx, qy, qz, qw, have_q, cx, cy, cz, n_obs):
    """One update's inputs into the one-step chunk `inp` (module docstring), `out` reset
    (a one-step call writes only what its step has); n_obs -1: no camera frame, 0: a frame
    that saw nothing, else its observations (the first cx, cy, cz, the others already in
    inp.obs). Returns whether the force was used."""
    used = have_f and np.isfinite(fx) and np.isfinite(fy) and np.isfinite(fz)
    if used:
        if have_q:  # scipy's Rotation.from_quat(q).as_matrix() of the normalised q
            n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            x, y, z, w = qx / n, qy / n, qz / n, qw / n
            x2, y2, z2, w2 = x * x, y * y, z * z, w * w
            xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
            r00, r01, r02 = x2 - y2 - z2 + w2, 2.0 * (xy - zw), 2.0 * (xz + yw)
            r10, r11, r12 = 2.0 * (xy + zw), -x2 + y2 - z2 + w2, 2.0 * (yz - xw)
            r20, r21, r22 = 2.0 * (xz - yw), 2.0 * (yz + xw), -x2 - y2 + z2 + w2
        else:
            r00, r01, r02, r10, r11, r12 = g[9], g[10], g[11], g[12], g[13], g[14]
            r20, r21, r22 = g[15], g[16], g[17]
        s, b0, b1, b2 = g[4], g[5], g[6], g[7]
        if g[8] == 0.0:  # sensor axes: R (s F - b)
            a0, a1, a2 = s * fx - b0, s * fy - b1, s * fz - b2
            F0 = (r00 * a0 + r01 * a1) + r02 * a2
            F1 = (r10 * a0 + r11 * a1) + r12 * a2
            F2 = (r20 * a0 + r21 * a1) + r22 * a2
        else:  # world axes: s F - R b
            F0 = s * fx - ((r00 * b0 + r01 * b1) + r02 * b2)
            F1 = s * fy - ((r10 * b0 + r11 * b1) + r12 * b2)
            F2 = s * fz - ((r20 * b0 + r21 * b1) + r22 * b2)
        M = g[0]
        inp.u[0, 0, 0] = F0 / M + g[1]
        inp.u[0, 0, 1] = F1 / M + g[2]
        inp.u[0, 0, 2] = F2 / M + g[3]
        inp.noise[0, 0] = g[18]
    elif n_obs >= 0:  # a camera frame without a force sample: the held control, inflated
        for i in range(3):
            inp.u[0, 0, i] = last_u[0, i]
        inp.noise[0, 0] = g[18] + g[19]
    else:
        inp.noise[0, 0] = g[18]
    inp.noise[0, 1] = g[19]
    avail = used or n_obs >= 0
    inp.avail[0, 0] = avail
    inp.off[0, 0] = 0
    inp.off[0, 1] = max(n_obs, 0) if avail else 0
    if n_obs > 0:
        inp.obs[0, 0], inp.obs[0, 1], inp.obs[0, 2] = cx, cy, cz
    out.n_est[0, 0] = 0
    out.kl[0, 0] = np.nan
    out.fired[0, 0] = False
    for a in range(3):
        out.refs[0, 0, a] = np.nan
        for j in range(out.est.shape[2]):
            out.est[0, 0, j, a] = np.nan
        for c in range(3):
            out.est_cov[0, 0, a, c] = np.nan
    return used


@inner
def finish(out, res, used, m, P, i, ok):
    """res from the step's outputs and the estimate's [r, v] (m[i] (6,)) and covariance (P[i]
    (6, 6)) where ok; NaN where not. The position is the kernel's own estimate."""
    ok = ok and out.n_est[0, 0] > 0
    for a in range(RES):
        res[a] = np.nan
    if ok:
        for a in range(3):
            res[POS + a] = out.est[0, 0, 0, a]
        for a in range(3):
            res[VEL + a] = m[i, a + 3]
        for a in range(6):
            for c in range(6):
                res[COV + 6 * a + c] = P[i, a, c]
    for a in range(3):
        res[REF + a] = out.refs[0, 0, a]
    res[KL] = out.kl[0, 0]
    res[FIRED] = 1.0 if out.fired[0, 0] else 0.0
    res[N_EST] = out.n_est[0, 0]
    res[VALID] = 1.0 if ok else 0.0
    res[USED] = 1.0 if used else 0.0


# --- reading the estimate's Gaussian off each kernel's state --------------------------------


@inner
def read_mixture(st, out, res, used):
    """GM-PHD, STB-PHD, PHD-HA: the mixture is kept heaviest first, so the estimate (the
    heaviest, or the first above the threshold) is component 0 of trial 0."""
    finish(out, res, used, st.m[0], st.P[0], 0, st.status[0] == 0)


@inner
def read_gaussian(st, out, res, used):
    """The single Gaussians (kf, ukf, starting_point): m (1, 6), P (1, 6, 6)."""
    finish(out, res, used, st.m, st.P, 0, st.status[0] == 0)


@inner
def read_lmb(st, k, out, res, used):
    """LMB: the most likely track with r > extract, its heaviest component (lmb_advance's
    extraction: stable orders, the first of equals)."""
    best, ib = k.extract, -1
    for i in range(st.n[0]):
        if st.r[0, i] > best:
            best, ib = st.r[0, i], i
    jh = 0
    if ib >= 0:
        jh = ib * k.cap
        for j in range(ib * k.cap + 1, ib * k.cap + st.J[0, ib]):
            if st.w[0, j] > st.w[0, jh]:
                jh = j
    finish(out, res, used, st.m[0], st.P[0], jh, ib >= 0 and st.status[0] == 0)


@inner
def read_tpmbm(st, k, out, res, used, C):
    """TPMBM: the best hypothesis' likeliest Bernoulli with r > extract, the last state of
    its window (oldest first: the last 6 entries); C (1, 6, 6) and the returned mean scratch."""
    best, sb = k.extract, -1
    for d in range(st.n_in[0, 0]):
        s = st.slots[0, 0, d]
        if st.r[0, s] > best:
            best, sb = st.r[0, s], s
    mean = np.empty((1, 6))
    if sb >= 0:
        o = 6 * (st.length[0, sb] - 1)
        for a in range(6):
            mean[0, a] = st.m[0, sb, o + a]
            for c in range(6):
                C[0, a, c] = st.P[0, sb, o + a, o + c]
    finish(out, res, used, mean, C, 0, sb >= 0 and st.status[0] == 0)


@inner
def read_smc(st, k, out, res, used, C):
    """SMC-PHD: the cloud's weighted mean and covariance (smc_advance's moments, all six
    dimensions: the position block is the kernel's est_cov)."""
    n = st.n[0]
    mass = pairwise_sum(st.w[0], 0, n)
    mean = np.empty((1, 6))
    ok = n > 0 and ((k.max_weight and mass > 0) or mass > k.extract)
    if ok:
        moments(st.X[0], st.w[0], n, mass, mean[0], C[0], 6)
    finish(out, res, used, mean, C, 0, ok)


# --- one update per kernel: glue, the kernel over one step, the estimate ---------------------
# The persistent arrays travel in one StructRef (a pointer to unbox, ~0.4 us a call, where
# the named tuples' 40-odd arrays cost ~2 us). A compiled function cannot take another as an
# argument and stay in numba's on-disk cache, so each kernel has its own short driver.


@structref.register
class OnlineType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Online(structref.StructRefProxy):
    """What an update works on: the kernel's state, one-step inputs and outputs, its
    constants (`consts`; `noframe` the same for p_D = 0), the glue constants and the result
    (module docstring) -- the Tracker's own arrays, shared, not copied."""

    def __new__(cls, state, inputs, consts, noframe, outputs, glue, res):
        return structref.StructRefProxy.__new__(
            cls, state, inputs, consts, noframe, outputs, glue, res
        )


structref.define_proxy(
    Online, OnlineType, ["state", "inputs", "consts", "noframe", "outputs", "glue", "res"]
)


@inner
def prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    """load_step on the context: (force used, the step's constants -- a frame or none --,
    ok). Not ok, nothing done: the pose is not a unit quaternion (|q| = 1 +- UNIT_TOL; the
    Tracker then raises)."""
    k = c.consts if n >= 0 else c.noframe
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if hq and not UNIT2[0] <= n2 <= UNIT2[1]:
        return False, k, False
    used = load_step(c.state.last_u, c.inputs, c.outputs, c.glue, fx, fy, fz, hf, qx, qy, qz,
                     qw, hq, cx, cy, cz, n)  # fmt: skip
    return used, k, True


@njit(cache=True, nogil=True)
def phd_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    phd_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_mixture(c.state, c.outputs, c.res, used)
    return True


@njit(cache=True, nogil=True)
def phd_ha_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    phd_ha_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_mixture(c.state, c.outputs, c.res, used)
    return True


@njit(cache=True, nogil=True)
def kf_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    kf_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_gaussian(c.state, c.outputs, c.res, used)
    return True


@njit(cache=True, nogil=True)
def ukf_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    ukf_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_gaussian(c.state, c.outputs, c.res, used)
    return True


@njit(cache=True, nogil=True)
def lmb_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    lmb_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_lmb(c.state, k, c.outputs, c.res, used)
    return True


@njit(cache=True, nogil=True)
def tpmbm_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    tpmbm_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_tpmbm(c.state, k, c.outputs, c.res, used, np.empty((1, 6, 6)))
    return True


@njit(cache=True, nogil=True)
def smc_update(c, tau, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n):
    used, k, ok = prepare(c, fx, fy, fz, hf, qx, qy, qz, qw, hq, cx, cy, cz, n)
    if not ok:
        return False
    smc_advance(0, 1, tau, c.state, c.inputs, k, c.outputs)
    read_smc(c.state, k, c.outputs, c.res, used, np.empty((1, 6, 6)))
    return True


# the online driver of each chunk kernel (a filter's KERNEL)
UPDATES = {
    phd_advance: phd_update,
    phd_ha_advance: phd_ha_update,
    kf_advance: kf_update,
    ukf_advance: ukf_update,
    lmb_advance: lmb_update,
    tpmbm_advance: tpmbm_update,
    smc_advance: smc_update,
}
