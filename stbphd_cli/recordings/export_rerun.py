"""One trial of a run as a rerun recording (.rrd; rerun-sdk, extra [rerun]); open it with
`rerun FILE.rrd`. Timeline `time` (s, the step's t); world axes right-handed, z up, metres.

- world/truth, world/estimate, world/reference, world/observations, world/gripper
  (Points3D per step): the true CoG, the filter's estimate, the physics-only reference, the
  CoG measurements and the gripper (F/T sensor); world/NAME/path (LineStrips3D, static):
  each whole trajectory but the measurements', broken where a value is missing;
- world/estimate/covariance (Ellipsoids3D per step): the estimate's 95 % ellipsoid (below);
- world/cut (Boxes3D, Ellipsoids3D for a blob, per step): the cut, at the CoG, tilted with
  the gripper;
- plots/error_cm: the estimate's distance to the truth (cm); plots/kl/D and
  plots/kl/threshold: STB-PHD's D = KL(G_pre || N(r_ref, R)) and delta_th;
  plots/compensation/compensated (1 where D > delta_th: the compensation ran) and
  plots/compensation/gamma; plots/force/x, y, z: the F/T force (N). Scalars per step.

The 95 % ellipsoid of N(m, P) is {x : (x - m)^T P^-1 (x - m) <= chi2_3(0.95)}: with
P = V diag(lambda) V^T its half-axes are sqrt(chi2_3(0.95) lambda_i) along the columns of V.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stbphd_cli.recordings.export_ros import (
    cut_center,
    est_covariances,
    finite_rows,
    tilt_quaternions,
)
from stbphd_cli.recordings.readers import XYZ

if TYPE_CHECKING:
    from stbphd_cli.recordings.run_trial import RunTrial

COLORS = {
    "truth": (46, 160, 67),
    "estimate": (31, 119, 180),
    "reference": (255, 127, 14),
    "observations": (140, 140, 140),
    "gripper": (90, 90, 90),
    "cut": (217, 115, 115, 90),
    "x": (214, 39, 40),
    "y": (44, 160, 44),
    "z": (31, 119, 180),
}
CHI2_3_95 = 7.814727903251178  # scipy.stats.chi2.ppf(0.95, 3)


def ellipsoids(P: np.ndarray, level: float = CHI2_3_95) -> tuple[np.ndarray, np.ndarray]:
    """Half-axes (N, 3) and rotations (N, 4 quaternions x, y, z, w) of the ellipsoids
    x^T P^-1 x <= level of covariances P (N, 3, 3), from P = V diag(lambda) V^T (V turned
    into a proper rotation: det V = +1)."""
    from scipy.spatial.transform import Rotation

    lam, V = np.linalg.eigh(P)
    V = V * np.sign(np.linalg.det(V))[:, None, None]  # a reflection flips one axis: same set
    return np.sqrt(level * np.clip(lam, 0.0, None)), Rotation.from_matrix(V).as_quat()


def strips(p: np.ndarray) -> list[np.ndarray]:
    """The runs of finite rows of p (N, 3), each with 2 points or more."""
    ok = finite_rows(p)
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(int), 0]))
    return [p[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a > 1]


def write_trial_rrd(trial: RunTrial, path: Path) -> None:
    """The recording above, saved to `path`."""
    import rerun as rr

    s = trial.steps
    t = s["t"].to_numpy(dtype=float)
    xyz = lambda name: s[[f"{name}_{a}_m" for a in XYZ]].to_numpy(dtype=float)  # noqa: E731
    rec = rr.RecordingStream("stbphd", recording_id=f"{trial.run_dir.resolve()}#trial{trial.trial}")
    rec.save(str(path))

    def send(entity: str, mask: np.ndarray, columns) -> None:
        if mask.any():
            rec.send_columns(
                entity, indexes=[rr.TimeColumn("time", duration=t[mask])], columns=columns
            )

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for name, col in (
        ("truth", "true"),
        ("estimate", "est"),
        ("reference", "ref"),
        ("observations", "obs"),
        ("gripper", "grip"),
    ):
        p, ok = xyz(col), finite_rows(xyz(col))
        send(f"world/{name}", ok, rr.Points3D.columns(positions=p[ok]))
        # styles as static rows: they join every step's points (one colour per row breaks
        # the column layout of older rerun-sdk releases)
        rec.log(f"world/{name}", rr.Points3D.from_fields(colors=COLORS[name]), static=True)
        if name != "observations" and strips(p):
            rec.log(
                f"world/{name}/path",
                rr.LineStrips3D(strips(p), colors=COLORS[name], radii=0.0005),
                static=True,
            )
    est, P = xyz("est"), est_covariances(s)
    ok = finite_rows(est) & np.isfinite(P).all(axis=(1, 2))
    half, quat = ellipsoids(P[ok])
    send(
        "world/estimate/covariance",
        ok,
        rr.Ellipsoids3D.columns(centers=est[ok], half_sizes=half, quaternions=quat),
    )
    style = rr.Ellipsoids3D.from_fields(colors=COLORS["estimate"])
    rec.log("world/estimate/covariance", style, static=True)
    centre = cut_center(s)
    q = tilt_quaternions(s[["tilt_x_deg", "tilt_y_deg"]].to_numpy(dtype=float))
    ok = finite_rows(centre)
    half_cut = np.tile(np.asarray(trial.cut_size_m, float) / 2, (int(ok.sum()), 1))
    Cut = rr.Ellipsoids3D if trial.cut_shape == "blob" else rr.Boxes3D
    send(
        "world/cut",
        ok,
        Cut.columns(centers=centre[ok], half_sizes=half_cut, quaternions=q[ok]),
    )
    rec.log("world/cut", Cut.from_fields(colors=COLORS["cut"]), static=True)

    filt = trial.config.get("filter", {}) or {}
    kl = s["kl"].to_numpy(dtype=float)
    has_kl = np.isfinite(kl)
    err = s["error_cm"].to_numpy(dtype=float)
    F = s[[f"force_{a}_n" for a in XYZ]].to_numpy(dtype=float)
    avail = s["available"].to_numpy(dtype=bool) & finite_rows(F)
    series = [
        ("plots/error_cm", np.isfinite(err), err, "error (cm)", COLORS["estimate"]),
        ("plots/kl/D", has_kl, kl, "D = KL(G_pre, G_ref)", COLORS["estimate"]),
        (
            "plots/compensation/compensated",
            has_kl,
            s["compensated"].to_numpy(dtype=float),
            "compensated (D > threshold)",
            COLORS["estimate"],
        ),
    ]
    for key, entity, label in (
        ("kl_threshold", "plots/kl/threshold", "threshold delta_th"),
        ("gamma", "plots/compensation/gamma", "gamma"),
    ):
        if key in filt:  # STB-PHD's parameters
            const = np.full(t.size, float(filt[key]))
            series.append((entity, has_kl, const, label, COLORS["reference"]))
    for j, a in enumerate(XYZ):
        series.append((f"plots/force/{a}", avail, F[:, j], f"F_{a} (N)", COLORS[a]))
    for entity, mask, v, label, color in series:
        send(entity, mask, rr.Scalars.columns(scalars=v[mask]))
        rec.log(entity, rr.SeriesLines(names=label, colors=color), static=True)
    rec.flush()
    rec.disconnect()
