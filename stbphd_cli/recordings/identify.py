"""The held load from the wrench: mass, CoG (sensor frame) and force/torque bias.

The static half of Atkeson, An & Hollerbach (1986), as force_torque_tools' calibration
solves it offline: at rest the sensor reads the load's weight and its moment about the
sensor origin plus the sensor's bias. With g_s = R_ws^T g the gravity in the sensor frame
(R_ws the sensor's orientation in the world, g = (0, 0, -9.81) m/s^2), the force the
gripper applies to the load (the recording's convention, docs/recordings.md) is

    F = -m g_s + b_F,          tau = g_s x (m c) + b_tau = [g_s]_x (m c) + b_tau,

linear in theta_F = (m, b_F) and theta_tau = (m c, b_tau). Stacked over the static samples
the two blocks are separate ordinary least-squares problems (their noises are independent),
each with covariance sigma^2 (X^T X)^-1, sigma^2 = RSS / (rows - parameters). The CoG is
c = (m c) / m, its covariance by the delta method. The design's condition number (columns
scaled to unit norm) says whether the poses excite every parameter: gravity seen from one
direction in the sensor frame confounds m with b_F and the CoG component along it with
b_tau (e.g. every pose a rotation about the vertical).

Online (`RecursiveLoad`): the same regressors, one sample at a time, by recursive least
squares (no forgetting: it converges to the offline estimate on the same samples).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from stbphd_cli.units import GRAVITY

PARAMS_F = ("mass", "force bias x", "force bias y", "force bias z")
PARAMS_T = ("m c x", "m c y", "m c z", "torque bias x", "torque bias y", "torque bias z")


@dataclass(frozen=True)
class StaticRule:
    """A sample is static where, over `window` samples centred on it, the force changes
    slower than force_rate_n_s (N/s, the norm of the central difference) and the sensor
    turns slower than angular_rate_deg_s; stretches shorter than min_samples are dropped."""

    force_rate_n_s: float = 5.0
    angular_rate_deg_s: float = 2.0
    window: int = 5
    min_samples: int = 10


@dataclass(frozen=True)
class LoadEstimate:
    """The identified load and how well the data determine it (module docstring). Arrays
    (3,); pose_rms (P, 3): per static stretch its samples, force and torque residual rms."""

    mass_kg: float
    mass_kg_se: float
    cog_m: np.ndarray
    cog_m_se: np.ndarray
    force_bias_n: np.ndarray
    force_bias_n_se: np.ndarray
    torque_bias_nm: np.ndarray
    torque_bias_nm_se: np.ndarray
    n_samples: int
    pose_rms: np.ndarray
    condition: float
    force_rms_n: float
    torque_rms_nm: float
    warnings: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict:
        """The YAML of `stbphd identify --out`: plain floats and lists."""
        out: dict = {}
        for k in ("mass_kg", "cog_m", "force_bias_n", "torque_bias_nm"):
            for name in (k, f"{k}_se"):
                v = getattr(self, name)
                out[name] = float(v) if np.ndim(v) == 0 else [float(x) for x in v]
        out.update(
            n_samples=int(self.n_samples),
            n_poses=int(self.pose_rms.shape[0]),
            condition_number=float(self.condition),
            force_residual_rms_n=float(self.force_rms_n),
            torque_residual_rms_nm=float(self.torque_rms_nm),
            warnings=list(self.warnings),
            pose_residuals=[
                {"samples": int(n), "force_rms_n": float(f), "torque_rms_nm": float(t)}
                for n, f, t in self.pose_rms
            ],
        )
        return out


def skew(v: np.ndarray) -> np.ndarray:
    """[v]_x of v (..., 3): (..., 3, 3), [v]_x w = v x w."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def gravity_in_sensor(R_ws: np.ndarray) -> np.ndarray:
    """g_s = R_ws^T g for orientations R_ws (N, 3, 3): (N, 3)."""
    return np.einsum("nji,j->ni", R_ws, GRAVITY)


def regressors(g_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stacked designs of the force block (3N, 4) and the torque block (3N, 6)."""
    N = g_s.shape[0]
    eye = np.broadcast_to(np.eye(3), (N, 3, 3))
    XF = np.concatenate([-g_s[:, :, None], eye], axis=2).reshape(3 * N, 4)
    XT = np.concatenate([skew(g_s), eye], axis=2).reshape(3 * N, 6)
    return XF, XT


def _ols(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta, its covariance sigma^2 (X^T X)^-1 (inf where undetermined), residuals."""
    A = X.T @ X
    theta = np.linalg.lstsq(X, y, rcond=None)[0]
    r = y - X @ theta
    dof = max(1, X.shape[0] - X.shape[1])
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(A)
        if not np.isfinite(cov).all() or (np.diag(cov) < 0).any():
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        cov = np.full(A.shape, np.inf)
    return theta, cov, r


def condition(X: np.ndarray) -> tuple[float, np.ndarray]:
    """The condition number of X with unit-norm columns, and the right singular vector of
    its smallest singular value (the least excited combination of parameters)."""
    norms = np.linalg.norm(X, axis=0)
    U, s, Vt = np.linalg.svd(X / np.where(norms > 0, norms, 1.0), full_matrices=False)
    return (float(s[0] / s[-1]) if s[-1] > 0 else float("inf")), Vt[-1]


def identify_load(
    F_s: np.ndarray,
    tau_s: np.ndarray,
    g_s: np.ndarray,
    pose: np.ndarray,
    max_condition: float = 30.0,
) -> LoadEstimate:
    """Least-squares load from static samples: force F_s and torque tau_s (N, 3) in the
    sensor frame (the force on the load, N; the torque about the sensor origin, N m), the
    gravity in the sensor frame g_s (N, 3) and each sample's static stretch `pose` (N,)
    (for the residual per pose). A warning names the parameters the poses leave
    undetermined when a block's condition number exceeds max_condition."""
    N = F_s.shape[0]
    if N < 4:
        raise ValueError(f"{N} static samples: identification needs at least 4")
    XF, XT = regressors(g_s)
    thF, covF, rF = _ols(XF, F_s.reshape(-1))
    thT, covT, rT = _ols(XT, tau_s.reshape(-1))
    m, mc = float(thF[0]), thT[:3]
    var_m, cov_mc = covF[0, 0], covT[:3, :3]
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        c = mc / m
        cov_c = cov_mc / m**2 + np.outer(mc, mc) * var_m / m**4
    warnings = []
    cond = 0.0
    for X, names in ((XF, PARAMS_F), (XT, PARAMS_T)):
        k, v = condition(X)
        cond = max(cond, k)
        if k > max_condition:
            weak = [n for n, x in zip(names, v, strict=True) if abs(x) > 0.3]
            warnings.append(
                f"the poses do not excite {', '.join(weak)} (condition number {k:.3g} > "
                f"{max_condition:g}): tilt the sensor about more than one axis"
            )
    dirs = g_s / np.linalg.norm(g_s, axis=1, keepdims=True)
    spread = np.linalg.svd(dirs - 0 * dirs.mean(0), compute_uv=False)
    if spread.size >= 2 and spread[1] < 0.05 * spread[0]:
        warnings.append("gravity is seen from a single direction in the sensor frame")
    labels = np.unique(pose)
    rF3, rT3 = rF.reshape(N, 3), rT.reshape(N, 3)
    pose_rms = np.array(
        [
            [
                np.sum(pose == p),
                np.sqrt(np.mean(rF3[pose == p] ** 2)),
                np.sqrt(np.mean(rT3[pose == p] ** 2)),
            ]
            for p in labels
        ]
    )
    se = lambda C: np.sqrt(np.abs(np.diag(C)))  # noqa: E731
    return LoadEstimate(
        m,
        float(np.sqrt(var_m)),
        c,
        se(cov_c),
        thF[1:],
        se(covF)[1:],
        thT[3:],
        se(covT)[3:],
        N,
        pose_rms,
        cond,
        float(np.sqrt(np.mean(rF**2))),
        float(np.sqrt(np.mean(rT**2))),
        tuple(warnings),
    )


def static_stretches(
    t: np.ndarray, F: np.ndarray, R_ws: np.ndarray, rule: StaticRule = StaticRule()
) -> np.ndarray:
    """Label (N,) of each sample's static stretch (0, 1, ...), -1 where not static
    (StaticRule). t (N,) s, F (N, 3) N, R_ws (N, 3, 3)."""
    N = t.size
    h = max(1, int(rule.window) // 2)
    lo, hi = np.maximum(np.arange(N) - h, 0), np.minimum(np.arange(N) + h, N - 1)
    dt = np.where(hi > lo, t[hi] - t[lo], np.inf)
    f_rate = np.linalg.norm(F[hi] - F[lo], axis=1) / dt
    rel = np.einsum("nji,njk->nik", R_ws[lo], R_ws[hi])  # R_lo^T R_hi
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    w_rate = np.degrees(np.arccos(cos)) / dt
    still = (f_rate < rule.force_rate_n_s) & (w_rate < rule.angular_rate_deg_s)
    return label_runs(still, int(rule.min_samples))


def label_runs(mask: np.ndarray, min_samples: int) -> np.ndarray:
    """Contiguous runs of True numbered 0, 1, ... (runs shorter than min_samples -> -1)."""
    labels = np.full(mask.size, -1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    n = 0
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a >= min_samples:
            labels[a:b] = n
            n += 1
    return labels


class RecursiveLoad:
    """The force block of identify_load, one sample at a time: a Kalman filter on the
    constant theta = (m, b_F) (4,) with covariance P (4, 4) and white force noise of
    variance r (N^2) per axis -- recursive least squares, which converges to the offline
    estimate on the same samples (exactly the regularised one: theta = (P0^-1 + Phi^T
    Phi / r)^-1 (P0^-1 theta0 + Phi^T F / r)). The default prior is diffuse (P = p0 I, r =
    1) and the noise variance is then estimated on the way from the a-priori residuals
    (rss). For a sample in motion pass the apparent gravity g - a (sensor frame) for g_s."""

    __slots__ = ("theta", "P", "r", "n", "rss")

    def __init__(
        self, theta0: np.ndarray | None = None, P0: np.ndarray | None = None, r: float = 1.0
    ) -> None:
        self.theta = np.zeros(4) if theta0 is None else np.array(theta0, dtype=float)
        self.P = np.eye(4) * 1e6 if P0 is None else np.array(P0, dtype=float)
        self.r = float(r)
        self.n = 0
        self.rss = np.zeros(1)

    def update(self, F_s: np.ndarray, g_s: np.ndarray) -> None:
        """One sample: F_s = -m g_s + b_F (3,), three scalar updates (in place)."""
        _rls_update(self.theta, self.P, self.rss, F_s, g_s, self.r)
        self.n += 1

    @property
    def mass(self) -> tuple[float, float]:
        """The mass estimate and its standard error (the noise variance estimated from the
        residuals when r is the diffuse default 1, else r)."""
        if self.r == 1.0:
            s2 = self.rss[0] / max(1, 3 * self.n - 4)
        else:
            s2 = 1.0
        return float(self.theta[0]), float(np.sqrt(self.P[0, 0] * s2))


@njit(cache=True)
def _rls_update(theta, P, rss, F, g, r):
    """For i = 0, 1, 2 with phi = -g_i e_0 + e_(1+i): s = r + phi^T P phi, k = P phi / s,
    e = F_i - phi^T theta, theta += k e, P -= k (P phi)^T, rss += e^2 / s (times r)."""
    Pphi = np.empty(4)
    for i in range(3):
        for a in range(4):
            Pphi[a] = -g[i] * P[a, 0] + P[a, 1 + i]
        s = r + (-g[i] * Pphi[0] + Pphi[1 + i])
        e = F[i] - (-g[i] * theta[0] + theta[1 + i])
        for a in range(4):
            theta[a] += Pphi[a] / s * e
        for a in range(4):
            for c in range(4):
                P[a, c] -= Pphi[a] * Pphi[c] / s
        rss[0] += e * e / s * r


def track_mass(
    F: np.ndarray, g_app: np.ndarray, force_std: float, bias_std: float, guess_rel_std: float = 0.5
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mass and the force bias over a stream, step by step, as `mass=auto` gives them
    to the CoG filters: a RecursiveLoad over the force samples F (N, 3) (NaN rows: lost,
    skipped) with the apparent gravity g_app = g - a (N, 3) of each, world axes. Prior: m
    from the first sample as if it hung still, |F| / |g_app|, with relative std
    guess_rel_std; the bias N(0, bias_std^2 I) (the sensor's datasheet); noise variance
    force_std^2. Returns after each step the mass (N,), its standard error (N,) and the
    bias (N, 3) (before the first sample: the prior)."""
    N = F.shape[0]
    out = np.full((N, 5), np.nan)
    ok = np.isfinite(F).all(axis=1)
    if not ok.any():
        raise ValueError("mass=auto: the stream has no force sample")
    k0 = int(np.argmax(ok))
    guess = float(np.linalg.norm(F[k0]) / np.linalg.norm(g_app[k0]))
    P0 = np.diag([(guess_rel_std * guess) ** 2, *([max(bias_std, 1e-9) ** 2] * 3)])
    est = RecursiveLoad(np.array([guess, 0.0, 0.0, 0.0]), P0, max(force_std, 1e-9) ** 2)
    row = np.array([guess, guess_rel_std * guess, 0.0, 0.0, 0.0])
    for k in range(N):
        if ok[k]:
            est.update(F[k], g_app[k])
            row = np.array([*est.mass, *est.theta[1:]])
        out[k] = row
    return out[:, 0], out[:, 1], out[:, 2:]
