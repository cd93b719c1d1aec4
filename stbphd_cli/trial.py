"""One trial, end to end: config -> scenario -> measurements -> filter -> metrics.

Returns plain arrays/dicts; run.py turns them into Parquet.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from stbphd_cli import grasp, metrics, recording
from stbphd_cli.closed_loop import run_closed_loop
from stbphd_cli.filters.base import Trace, run_filter
from stbphd_cli.filters.gm_phd import diag_cov
from stbphd_cli.filters.model import cog_model
from stbphd_cli.meat import build_meat, mass_and_volume
from stbphd_cli.registry import CONTROLLERS, FILTERS
from stbphd_cli.scenario import Measurements, Truth, obs_covariance, sense, simulate, trial_rngs


def build_filter(cfg: DictConfig, mass: float):
    """The registered filter named by cfg.filter, on the shared CoG model."""
    fc = cfg.filter
    model = cog_model(float(cfg.tau), mass, float(cfg.sensor.force_std),
                      float(fc.get("accel_std", 0.0)), obs_covariance(cfg.sensor))
    return FILTERS.get(fc.name).build(fc, model), model


def prior_cov(cfg: DictConfig) -> np.ndarray:
    """P0 from the filter's init_pos_std_cm / init_vel_std_cm_s."""
    return diag_cov(float(cfg.filter.init_pos_std_cm) / 100, float(cfg.filter.init_vel_std_cm_s) / 100)


def prior(cfg: DictConfig, truth: Truth, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The filter's prior N(m0, P0) at grasp: the true initial state plus a draw from P0, so
    the prior is exactly as good as it claims to be."""
    return prior_at(cfg, truth.cog[0], truth.vel[0], rng)


def prior_at(cfg: DictConfig, cog0: np.ndarray, vel0: np.ndarray, rng: np.random.Generator):
    P0 = prior_cov(cfg)
    return np.concatenate([cog0, vel0]) + rng.multivariate_normal(np.zeros(6), P0), P0


def recorded_scenario(cfg: DictConfig, rngs) -> tuple[Truth, Measurements, np.ndarray]:
    """Truth (NaN where the recording has none), measurements and prior mean from
    cfg.recording."""
    rec = recording.load(cfg.recording, cfg)
    n = rec.t.size
    nan = np.full((n + 1, 3), np.nan)
    cog = nan.copy()
    cog[0] = rec.prior[:3]
    if rec.truth is not None:
        cog[1:] = rec.truth
    t = np.concatenate([[rec.t[0] - float(cfg.tau)], rec.t])
    meat = build_meat(cfg.meat, rngs["meat"])
    return Truth(meat, t, cog, nan.copy(), nan[1:], nan[1:], nan.copy(), nan.copy()), rec.meas, rec.prior


def run_trial(cfg: DictConfig, trial: int) -> tuple[Truth, Measurements, Trace, dict, dict]:
    """Returns the truth, the measurements, the filter trace, the summary metrics and the
    per-step metrics of trial `trial`."""
    rngs = trial_rngs(int(cfg.seed), trial)
    filt, model = build_filter(cfg, mass_and_volume(cfg.meat)[0])
    n_steps = int(round(float(cfg.T) / float(cfg.tau)))
    tilts = rates = np.zeros((n_steps, 2))
    if cfg.source.name == "recording":
        truth, meas, m0 = recorded_scenario(cfg, rngs)
        trace = run_filter(filt, model, meas, m0, prior_cov(cfg), rngs["particles"])
        tilts = rates = np.full((meas.available.size, 2), np.nan)
    elif cfg.controller.name != "none":
        ctrl = CONTROLLERS.get(cfg.controller.name).build(cfg.controller, float(cfg.tau))
        priors: list = []

        def prior_fn(r, v):
            priors.append(prior_at(cfg, r, v, rngs["filter"]))
            return priors[-1]

        truth, meas, trace, tilts, rates = run_closed_loop(cfg, rngs, filt, model, ctrl, prior_fn)
        m0 = priors[0][0]
    else:
        truth = simulate(cfg, rngs)
        meas = sense(truth, cfg, rngs)
        m0, P0 = prior(cfg, truth, rngs["filter"])
        trace = run_filter(filt, model, meas, m0, P0, rngs["particles"])
    mc = cfg.metrics
    summary, per_step = metrics.summarize(trace.est, trace.n_est, trace.est_cov, truth.cog[1:],
                                          float(mc.ospa_c_cm) / 100, float(mc.ospa_p), int(mc.atcd_window))
    n = meas.available.size
    if cfg.source.name == "simulator":
        g, g_steps = grasp.outcome(truth.t, truth.cog, truth.vel, truth.grip, truth.grip_vel,
                                   truth.meat.mass, truth.meat.claws, float(cfg.tau), cfg.grasp)
    else:  # a recording has no true gripper-relative state to judge the grasp by
        g = {k: float("nan") for k in ("tc_time_s", "peak_moment_nm", "friction_capacity_nm")}
        g.update(success=False, slipped=False)
        g_steps = {"moment_nm": np.full(n + 1, np.nan), "slipped": np.zeros(n + 1, dtype=bool)}
    summary.update(g)
    summary["correction_effort_deg"] = float(np.degrees(np.abs(rates).sum() * float(cfg.tau)))
    per_step.update({"moment_nm": g_steps["moment_nm"][1:], "slipped": g_steps["slipped"][1:],
                     "tilt_x_deg": np.degrees(tilts[:, 0]), "tilt_y_deg": np.degrees(tilts[:, 1]),
                     "tilt_rate_x_deg_s": np.degrees(rates[:, 0]), "tilt_rate_y_deg_s": np.degrees(rates[:, 1])})
    ref_err = np.linalg.norm(trace.ref - truth.cog[1:], axis=1)
    summary.update({
        "has_truth": bool(np.isfinite(truth.cog[1:]).all(axis=1).any()),
        "ref_error_cm": float(np.nanmean(ref_err)) * 100 if np.isfinite(ref_err).any() else float("nan"),
        "obs_error_cm": _obs_error(meas, truth) * 100,
        "loss_fraction": float(1.0 - meas.available.mean()),
        "compensated_fraction": float(trace.compensated.mean()),
        "comp_time_s": trace.seconds,
        "comp_time_per_step_us": trace.seconds / n * 1e6,
        "mass_kg": truth.meat.mass,
        "volume_m3": truth.meat.volume,
        "steps": n,
        **{f"true_start_{a}_cm": float(v) * 100 for a, v in zip("xyz", truth.cog[0])},
        **{f"true_end_{a}_cm": float(v) * 100 for a, v in zip("xyz", truth.cog[-1])},
        **{f"prior_{k}": float(v) for k, v in zip(("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"), m0)},
    })
    return truth, meas, trace, summary, per_step


def _obs_error(meas: Measurements, truth: Truth) -> float:
    """Mean distance of the true-target observations (raw sensor quality, for reference)."""
    ok = meas.available & meas.detected & np.isfinite(truth.cog[1:]).all(axis=1)
    if not ok.any():
        return float("nan")
    return float(np.linalg.norm(meas.obs[ok, 0] - truth.cog[1:][ok], axis=1).mean())
