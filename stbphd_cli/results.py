"""What a trial writes: its per-step rows and its summary values, computed from arrays of B
trials at once (the pipeline's chunk, pipeline/chunk.py).

Data flow: a stage's outputs -> TrialArrays (leading trial axis) -> score (metrics, grasp
outcome, the trial's own figures) -> step_columns / summary_columns -> Parquet (run.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from stbphd_cli.scoring import grasp, metrics
from stbphd_cli.scoring.kernels import grouped_means, nan_means
from stbphd_cli.streams import MeasurementBatch
from stbphd_cli.units import from_cm, to_cm

PRIOR_KEYS = ("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s")


@dataclass(frozen=True)
class TrialArrays:
    """B trials of N steps, every array with a leading trial axis: trial (B,) numbers; the
    truth t (B, N+1), cog, vel, grip, grip_vel (B, N+1, 3), force, torque (B, N, 3) the claw
    wrench, mass, volume (B,), claws (B, n, 3); the measurements; the filter's outputs est
    (B, N, K, 3) NaN-padded, n_est (B, N), est_cov (B, N, 3, 3), kl (B, N), compensated
    (B, N), ref (B, N, 3), its seconds (B,); the prior mean m0 (B, 6), the filter's mass
    (B,), the CoG computation's seconds (B,), the posture tilt and tilt rate (B, N, 2) rad
    and rad/s; `graded` whether the grasp can be judged (a simulated truth)."""

    trial: np.ndarray
    t: np.ndarray
    cog: np.ndarray
    vel: np.ndarray
    grip: np.ndarray
    grip_vel: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    mass: np.ndarray
    volume: np.ndarray
    claws: np.ndarray
    meas: MeasurementBatch
    est: np.ndarray
    n_est: np.ndarray
    est_cov: np.ndarray
    kl: np.ndarray
    compensated: np.ndarray
    ref: np.ndarray
    seconds: np.ndarray
    m0: np.ndarray
    filter_mass: np.ndarray
    cog_seconds: np.ndarray
    tilts: np.ndarray
    rates: np.ndarray
    graded: bool
    columns: dict = field(default_factory=dict)  # per-trial summary columns (B,) each

    @property
    def size(self) -> int:
        return int(self.trial.shape[0])


def concat(parts: list[TrialArrays]) -> TrialArrays:
    """The trials of several TrialArrays in order (estimate slots padded to the widest)."""
    K = max(p.est.shape[2] for p in parts)

    def widen(e: np.ndarray) -> np.ndarray:
        if e.shape[2] == K:
            return e
        out = np.full(e.shape[:2] + (K, 3), np.nan)
        out[:, :, : e.shape[2]] = e
        return out

    out = {}
    for f in fields(TrialArrays):
        vals = [getattr(p, f.name) for p in parts]
        if f.name == "meas":
            out[f.name] = MeasurementBatch.concat(vals)
        elif f.name == "est":
            out[f.name] = np.concatenate([widen(v) for v in vals])
        elif f.name == "graded":
            out[f.name] = vals[0]
        elif f.name == "columns":
            out[f.name] = {k: np.concatenate([v[k] for v in vals]) for k in vals[0]}
        else:
            out[f.name] = np.concatenate(vals)
    return TrialArrays(**out)


def score(a: TrialArrays, tau: float, mc, gc) -> tuple[dict, dict]:
    """The per-trial summary values (each (B,)) and per-step series (each (B, N)) of B
    trials: the tracking metrics (metrics.summarize_batch with mc, a MetricsParams), the
    grasp outcome (grasp.outcome_batch with gc, a GraspParams; NaN for a recording), and
    the trial's own figures (reference and observation error, loss and compensated
    fractions, times, masses, start and end of the truth, the prior)."""
    B, N = a.n_est.shape
    truth = a.cog[:, 1:]
    summary, per_step = metrics.summarize_batch(
        a.est,
        a.n_est,
        a.est_cov,
        truth,
        from_cm(float(mc.ospa_c_cm)),
        float(mc.ospa_p),
        int(mc.atcd_window),
    )
    if a.graded:
        g, g_steps = grasp.outcome_batch(
            a.t[0], a.cog, a.vel, a.grip, a.grip_vel, a.mass, a.claws, tau, gc
        )
    else:  # a recording has no true gripper-relative state to judge the grasp by
        nan, no = np.full(B, np.nan), np.zeros(B, dtype=bool)
        g = dict(
            tc_time_s=nan, peak_moment_nm=nan, friction_capacity_nm=nan, success=no, slipped=no
        )
        g_steps = {"moment_nm": np.full((B, N + 1), np.nan), "slipped": np.zeros((B, N + 1), bool)}
    summary.update(g)
    # each trial's |rates| summed as one contiguous row: numpy's pairwise order, that of
    # np.abs(rates[b]).sum() (a sum over two axes may add in another)
    effort = np.abs(a.rates).reshape(B, 2 * N).sum(axis=1) * tau
    summary["correction_effort_deg"] = np.degrees(effort)
    per_step.update(
        {
            "moment_nm": g_steps["moment_nm"][:, 1:],
            "slipped": g_steps["slipped"][:, 1:],
            "tilt_x_deg": np.degrees(a.tilts[:, :, 0]),
            "tilt_y_deg": np.degrees(a.tilts[:, :, 1]),
            "tilt_rate_x_deg_s": np.degrees(a.rates[:, :, 0]),
            "tilt_rate_y_deg_s": np.degrees(a.rates[:, :, 1]),
        }
    )
    ref_err = np.linalg.norm(a.ref - truth, axis=2)
    summary.update(
        {
            "has_truth": np.isfinite(truth).all(axis=2).any(axis=1),
            "ref_error_cm": to_cm(nan_means(ref_err)),
            "obs_error_cm": to_cm(_obs_error(a, truth)),
            "loss_fraction": 1.0 - a.meas.available.sum(axis=1) / N,
            "compensated_fraction": a.compensated.sum(axis=1) / N,
            "comp_time_s": a.seconds,
            "cog_time_s": a.cog_seconds,
            "comp_time_per_step_us": a.seconds / N * 1e6,
            "mass_kg": a.mass,
            "filter_mass_kg": a.filter_mass,
            "volume_m3": a.volume,
            "steps": np.full(B, N),
            **{f"true_start_{x}_cm": to_cm(a.cog[:, 0, i]) for i, x in enumerate("xyz")},
            **{f"true_end_{x}_cm": to_cm(a.cog[:, -1, i]) for i, x in enumerate("xyz")},
            **{f"prior_{k}": a.m0[:, i] for i, k in enumerate(PRIOR_KEYS)},
        }
    )
    return summary, per_step


def _obs_error(a: TrialArrays, truth: np.ndarray) -> np.ndarray:
    """Mean distance of the true-target observations (raw sensor quality) per trial (B,)."""
    m = a.meas
    ok = m.available & m.detected & np.isfinite(truth).all(axis=2)
    first = m.obs[m.off[:, :-1][ok]]  # a detected step's first observation is the true one
    d = np.linalg.norm(first - truth[ok], axis=1)
    offsets = np.concatenate([[0], np.cumsum(ok.sum(axis=1))]).astype(np.int64)
    return grouped_means(np.ascontiguousarray(d), offsets)


def step_columns(a: TrialArrays, per_step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """One row per step of every trial (B N rows, trial by trial); positions in metres,
    force in N."""
    B, N = a.n_est.shape
    cols: dict[str, np.ndarray] = {
        "trial": np.repeat(a.trial, N),
        "step": np.tile(np.arange(1, N + 1), B),
        "t": a.t[:, 1:].ravel(),
    }
    for name, arr, unit in (
        ("true", a.cog[:, 1:], "m"),
        ("ref", a.ref, "m"),
        ("obs", a.meas.first_obs(), "m"),
        ("est", a.est[:, :, 0], "m"),
        ("grip", a.grip[:, 1:], "m"),
        ("force", a.meas.force, "n"),
        ("force_true", a.force, "n"),
        ("torque", a.meas.torque, "nm"),
    ):
        for i, ax in enumerate("xyz"):
            cols[f"{name}_{ax}_{unit}"] = arr[:, :, i].ravel()
    cols.update(
        {
            "n_obs": a.meas.n_obs.ravel(),
            "n_est": a.n_est.ravel(),
            "available": a.meas.available.ravel(),
            "detected": a.meas.detected.ravel(),
            "kl": a.kl.ravel(),
            "compensated": a.compensated.ravel(),
            "cov_trace_m2": np.trace(a.est_cov, axis1=2, axis2=3).ravel(),
            # the heaviest estimate's position covariance, its six distinct entries
            **{
                f"est_cov_{'xyz'[i]}{'xyz'[j]}_m2": a.est_cov[:, :, i, j].ravel()
                for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
            },
            **{k: v.ravel() for k, v in per_step.items()},
        }
    )
    return cols


def summary_columns(keys: dict, a: TrialArrays, summary: dict) -> dict[str, np.ndarray]:
    """One row per trial: the job's key columns, the trial number and its summary values."""
    B = a.size
    out: dict[str, np.ndarray] = {}
    for k, v in keys.items():
        out[k] = np.array([v] * B, dtype=object) if isinstance(v, str) else np.full(B, v)
    out["trial"] = a.trial
    out.update(a.columns)
    out.update(summary)
    return out
