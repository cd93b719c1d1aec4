"""GM-PHD and STB-PHD: equivalence with a Kalman filter, the compensation formula, and
covariance health under any loss pattern."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stbphd_cli.filters import run_filter
from stbphd_cli.filters.stb_phd import compensation_covariance
from stbphd_cli.pipeline import build_filter
from stbphd_cli.pipeline.single import run_trial, trial_inputs
from stbphd_cli.streams import control_input


def scenario(cfg, trial=0):
    i = trial_inputs(cfg, trial)
    return i.truth, i.meas, i.filt, i.model, i.m0, i.P0


def test_lost_step_holds_control_and_inflates(make_cfg):
    cfg = make_cfg("filter=gm_phd", "filter.birth_weight=0")
    truth, meas, filt, model, m0, P0 = scenario(cfg)
    s = filt.init(m0, P0)
    u = np.array([0.01, -0.02, 0.03])
    s = filt.predict(s, u)
    s2 = filt.predict(s, None)
    np.testing.assert_allclose(s2.gm.means[0], model.F @ s.gm.means[0] + model.B @ u)
    np.testing.assert_allclose(
        s2.gm.covs[0], model.F @ s.gm.covs[0] @ model.F.T + model.Q + filt.Q_missing
    )


def test_compensation_covariance_by_hand():
    R = np.diag([3.0, 3.0, 1.0])
    e = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [1.0, 2.0, 2.0]])
    C = (np.outer(e[0], e[0]) + np.outer(e[1], e[1]) + np.outer(e[2], e[2])) / 2
    got = compensation_covariance(R, e, 0.7, 0.0)
    np.testing.assert_allclose(got, 0.7 * R + 0.3 * C)
    np.testing.assert_allclose(compensation_covariance(R, e, 1.0, 0.0), R)


def stb(make_cfg, *ov):
    cfg = make_cfg("filter.kl_threshold=0", *ov)
    return cfg, scenario(cfg)


@pytest.mark.parametrize("gamma", [0.0, 1.0, 0.5])
def test_gamma_limits(make_cfg, gamma):
    """gamma = 0: never compensates, identical to GM-PHD. gamma = 1: every triggered step
    puts the estimate exactly on the reference. 0 < gamma < 1: strictly between."""
    cfg, (truth, meas, filt, model, m0, P0) = stb(make_cfg, f"gamma={gamma}")
    trace = run_filter(filt, model, meas, m0, P0)
    if gamma == 0.0:
        assert not trace.compensated.any()
        plain = build_filter(make_cfg("filter=gm_phd"), truth.mass)[0]
        base = run_filter(plain, model, meas, m0, P0)
        np.testing.assert_array_equal(np.nan_to_num(base.est), np.nan_to_num(trace.est))
        return
    fired = trace.compensated & (trace.n_est > 0)
    assert fired.mean() > 0.5
    gap = np.linalg.norm(trace.first[fired] - trace.ref[fired], axis=1)
    if gamma == 1.0:
        np.testing.assert_allclose(gap, 0.0, atol=1e-12)
    else:
        assert (gap > 0).all()


def test_correction_by_hand():
    """One component, H = [I 0]: m+ = m + K (r - H m), K = g P H^T (g H P H^T + (1-g) R_t)^-1."""
    from stbphd_cli.filters.stb_phd import compensate

    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    P = A @ A.T + np.eye(6)
    m, r = rng.normal(size=6), rng.normal(size=3)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    R_t = np.diag([0.5, 0.4, 0.3])
    g = 0.3
    K = g * P @ H.T @ np.linalg.inv(g * H @ P @ H.T + (1 - g) * R_t)
    means, covs = compensate(m[None], P[None], r, R_t, H, g)
    np.testing.assert_allclose(means[0], m + K @ (r - H @ m), atol=1e-12)
    I_KH = np.eye(6) - K @ H
    np.testing.assert_allclose(covs[0], I_KH @ P @ I_KH.T + K @ R_t @ K.T, atol=1e-12)


def assert_spd(P):
    np.testing.assert_allclose(P, np.swapaxes(P, -1, -2), atol=1e-15)
    assert (np.linalg.eigvalsh(P) > 0).all()


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.booleans(), min_size=1, max_size=150),
    st.sampled_from([0.0, 0.3, 0.7, 1.0]),
    st.sampled_from(["dead_reckoning", "one_step"]),
)
def test_covariances_stay_spd_under_any_loss_pattern(make_cfg, pattern, gamma, reference):
    cfg = make_cfg(f"gamma={gamma}", f"filter.reference={reference}", "filter.kl_threshold=0")
    truth, meas, filt, model, m0, P0 = scenario(cfg)
    n = min(len(pattern), meas.available.size)
    avail = np.array(pattern[:n])
    u = control_input(meas.force, model.mass)
    s = filt.init(m0, P0)
    for k in range(n):
        s, out = filt.step(
            s,
            u[k] if avail[k] and meas.available[k] else None,
            meas.observations(k) if avail[k] else np.zeros((0, 3)),
        )
        assert_spd(s.phd.gm.covs)
        assert (s.phd.gm.weights >= 0).all()
        assert_spd(s.R_t[None])


def test_total_loss_for_1000_steps_keeps_spd_covariances(make_cfg):
    cfg = make_cfg("filter.kl_threshold=0")
    truth, meas, filt, model, m0, P0 = scenario(cfg)
    s = filt.init(m0, P0)
    s, _ = filt.step(s, control_input(meas.force[0], model.mass), meas.observations(0))
    for _ in range(1000):
        s, out = filt.step(s, None, np.zeros((0, 3)))
    assert_spd(s.phd.gm.covs)
    assert np.isfinite(s.phd.gm.means).all()
    # Uncertainty grows without data: position variance far above the prior.
    assert np.trace(s.phd.gm.covs[0][:3, :3]) > 100 * np.trace(P0[:3, :3])


def test_trials_are_deterministic(make_cfg):
    cfg = make_cfg("loss=0.1", "sensor.clutter_rate=0.5")
    a, b = run_trial(cfg, 3), run_trial(cfg, 3)
    np.testing.assert_array_equal(np.nan_to_num(a[2].est), np.nan_to_num(b[2].est))
    sa = {k: v for k, v in a[3].items() if not k.startswith("comp_time")}
    sb = {k: v for k, v in b[3].items() if not k.startswith("comp_time")}
    assert sa == pytest.approx(sb, nan_ok=True)
    c = run_trial(cfg, 4)
    assert not np.allclose(np.nan_to_num(a[2].est), np.nan_to_num(c[2].est))


def test_the_gate_is_scipys_chi_square_quantile_bit_for_bit():
    """gate_threshold computes chi2.ppf through scipy.special (scipy.stats costs 1 s to
    import): the same number to the last bit over probabilities and dimensions."""
    from scipy.stats import chi2

    from stbphd_cli.filters.common import gate_threshold

    for dim in (1, 2, 3, 6):
        for prob in np.linspace(0.001, 0.99999, 301):
            assert gate_threshold(prob, dim) == float(chi2.ppf(prob, df=dim))
    assert gate_threshold(0.95, 3) == pytest.approx(7.814727903251178, rel=1e-15)
