"""The world the filters face (sim/world.py, pipeline/sensing.py): each knob does what
docs/method.md §4a says, checked against an independent computation; every knob draws from its
own stream; the calibration story (mass sources, the force uncertainty the filters are told)
by hand; kinematic prediction never uses the force; each reading of Algorithm 1 changes
STB-PHD's output only as documented."""

from dataclasses import replace

import numpy as np
import pytest

from stbphd_cli.filters import run_filter
from stbphd_cli.pipeline import (
    build_filter,
    filtering,
    known_start,
    prepare,
    resolve,
    run_chunk,
    sensing,
)
from stbphd_cli.pipeline.single import run_trial, trial_inputs
from stbphd_cli.pipeline.stages import given_mass
from stbphd_cli.pipeline.truth import simulate
from stbphd_cli.plugins import load_plugins
from stbphd_cli.registry import FILTERS
from stbphd_cli.sim import world as worlds
from stbphd_cli.streams import control_input
from stbphd_cli.units import GRAVITY, G

load_plugins()
EPS = np.finfo(float).eps


def observed(make_cfg, *ov, trials=(0,)):
    """(job, truth, sensors, measurements) of the trials."""
    job = prepare(resolve(make_cfg(*ov)))
    tr = np.asarray(trials)
    truth, _ = simulate(job, tr)
    sn = sensing.sensors(job.spec, job.spec.seed, tr, job.s, truth.mass)
    meas = sensing.step_range(
        sn, 0, job.spec.steps, truth.fine.force, truth.acc, truth.torque, truth.target
    )
    return job, truth, sn, meas


def test_the_ideal_world_is_the_filter_model(make_cfg):
    """world=ideal: every knob off, one fine step a filter step, the F/T sample the claw
    force of the step, one camera frame at each step's end seeing the CoG, the mass given,
    the prior the truth plus a draw from P0."""
    job, truth, sn, meas = observed(make_cfg, "loss=0")
    assert job.ideal and job.s == 1 and sn.L == 0 and sn.alpha == 1.0
    np.testing.assert_array_equal(sn.clean, truth.force)
    np.testing.assert_array_equal(truth.target, truth.fine.cog)
    np.testing.assert_array_equal(sn.frame_step[0], np.arange(job.spec.steps))
    np.testing.assert_array_equal(sn.frame_index[0], np.arange(1, job.spec.steps + 1))
    det = meas.detected[0]
    first = meas.first_obs()[0]
    np.testing.assert_allclose(
        first[det] - truth.cog[0, 1:][det], sn.frame_error[0][det], atol=1e-15
    )
    assert given_mass(job, sn, np.array([0]), truth.mass)[0] == truth.mass[0]
    assert not worlds.is_ideal(resolve(make_cfg("world=paper")).world)


def test_ft_window_mean_last_and_latency_by_hand(make_cfg):
    """The driver's reading of step k: the mean (or the last) of the raw samples taken in
    [t_k - L, t_{k+1} - L), the sensor's first sample before the lift; L = round(latency /
    dt) fine samples (8 ms at 500 Hz: 4). No low-pass or gain here: the raw sample is the
    claw force."""
    ov = ("world.ft_rate_hz=500", "T=1")
    for how in ("mean", "last"):
        job, truth, sn, _ = observed(
            make_cfg, *ov, f"world.ft_decimate={how}", "world.ft_latency_ms=8"
        )
        assert job.s == 25 and sn.L == 4
        F = truth.fine.force[0]
        for k in (0, 1, 7, 19):
            idx = np.maximum(np.arange(25 * k - 4, 25 * (k + 1) - 4), 0)
            want = F[idx].mean(axis=0) if how == "mean" else F[idx[-1]]
            np.testing.assert_allclose(sn.clean[0, k], want, rtol=1e-14)


def test_lowpass_is_a_first_order_filter(make_cfg):
    """alpha = 1 - exp(-2 pi f_c dt); a step from the sensor's first sample responds as
    1 - (1 - alpha)^j (the kernel on a synthetic force)."""
    job, truth, sn, _ = observed(make_cfg, "world.ft_rate_hz=500", "world.ft_cutoff_hz=20", "T=1")
    alpha = 1 - np.exp(-2 * np.pi * 20 * 0.002)
    assert sn.alpha == pytest.approx(alpha, rel=1e-15)
    F = np.zeros_like(truth.fine.force)
    F[:, 1:] = 1.0
    sensing.step_range(
        sn,
        0,
        job.spec.steps,
        F,
        np.broadcast_to(GRAVITY, truth.acc.shape),
        truth.torque,
        truth.target,
    )
    j = np.arange(1, 200)
    np.testing.assert_allclose(sn.hist[0, j, 0], 1 - (1 - alpha) ** j, atol=1e-12)


def test_gripper_compensation_residual_and_gain(make_cfg):
    """The wrist reads F_c + m_g (a_g - g); compensated with m_g (1 + eps), F_c - eps m_g
    (a_g - g) remains; the gain multiplies each axis by (1 + delta)."""
    ov = (
        "world.gripper_mass_kg=1.5",
        "world.gripper_mass_tolerance=0.02",
        "world.ft_gain_error=0.01",
    )
    job, truth, sn, _ = observed(make_cfg, *ov)
    eps, d = sn.units.gripper_error[0], sn.units.gain[0]
    assert eps != 0 and (d != 0).all()
    want = (truth.force[0] - eps * 1.5 * (truth.acc[:-1] - GRAVITY)) * (1 + d)
    np.testing.assert_allclose(sn.clean[0], want, rtol=1e-13)


def test_white_noise_at_the_raw_rate_averages_over_the_step(make_cfg):
    """sigma per raw sample: the mean of s = 25 samples has std sigma / 5; the last has
    sigma (400 trials x 100 steps x 3 axes: within 3 % of the chi-square spread)."""
    for how, factor in (("mean", 5.0), ("last", 1.0)):
        job, truth, sn, _ = observed(
            make_cfg, "world.ft_rate_hz=500", f"world.ft_decimate={how}", "sensor.force_std=0.15",
            trials=range(400),
        )  # fmt: skip
        assert sn.noise.std() == pytest.approx(0.15 / factor, rel=0.03)


def test_drift_variance_grows_linearly_in_time(make_cfg):
    """Random walk of intensity q: Var(b(t)) = q^2 t per axis."""
    job, truth, sn, _ = observed(
        make_cfg, "world.ft_drift_n_sqrt_s=0.5", "sensor.force_std=0", trials=range(3000)
    )
    for step in (19, 49, 99):
        var = sn.noise[:, step].var(axis=0)
        np.testing.assert_allclose(var, 0.5**2 * (step + 1) * 0.05, rtol=0.08)


def test_camera_frames_at_their_own_rate_latest_frame_rule(make_cfg):
    """30 Hz frames with a per-trial phase, handed over 50 ms after capture: step k takes
    the latest detected frame handed over in (t_k, t_{k+1}], observed where the cut was at
    capture (the fine sample nearest); a step with no frame handed over has no observation."""
    ov = ("world.camera_rate_hz=30", "world.camera_latency_ms=50", "world.ft_rate_hz=500", "loss=0")
    job, truth, sn, meas = observed(make_cfg, *ov, trials=range(5))
    tau, dt = 0.05, 0.05 / job.s
    for b in range(5):
        t = sn.frame_time[b]
        arrive = t + 0.05
        for k in range(job.spec.steps):
            cand = np.flatnonzero((arrive > k * tau + 1e-12) & (arrive <= (k + 1) * tau + 1e-12))
            det = [f for f in cand if sn.frame_u[b, f] < sn.units.p_detect[b]]
            if not det:
                assert not meas.detected[b, k]
                continue
            f = det[-1]
            j = int(round(t[f] / dt))
            want = truth.target[b, j] + sn.frame_error[b, f]
            np.testing.assert_allclose(meas.first_obs()[b, k], want, atol=1e-15)
            assert t[f] <= (k + 1) * tau - 0.05 + 1e-12  # captured at least the latency ago
    assert meas.detected.mean() > 0.9  # 30 Hz into 20 Hz steps: a frame nearly every step


def test_each_knob_draws_from_its_own_stream(make_cfg):
    """Turning one knob off leaves every other draw of the trial unchanged: the F/T gains
    with and without the mass error, the camera's errors with and without the F/T's gain
    error and drift, the sensors' noise with and without the camera's Student-t."""
    base = ("world=paper", "world.mass_source=scale")
    _, _, a, _ = observed(make_cfg, *base, trials=range(6))
    _, _, b, _ = observed(make_cfg, *base, "world.mass_error=0", trials=range(6))
    np.testing.assert_array_equal(a.units.gain, b.units.gain)
    _, _, c, _ = observed(
        make_cfg, *base, "world.ft_gain_error=0", "world.ft_drift_n_sqrt_s=0", trials=range(6)
    )
    np.testing.assert_array_equal(a.frame_error, c.frame_error)
    np.testing.assert_array_equal(a.frame_u, c.frame_u)
    _, _, d, _ = observed(make_cfg, *base, "world.camera_dof=null", trials=range(6))
    np.testing.assert_array_equal(a.units.gain, d.units.gain)
    assert not np.array_equal(a.frame_error, d.frame_error)  # the t-scales are gone


def test_mass_sources(make_cfg):
    """given: M; scale: M (1 + e), e ~ N(0, mass_error^2); volume: the same with
    volume_error; ft: the static weighing by this F/T, M (1 + delta_z) + (b_z + e) / g,
    its gain and bias shared with its readings (so F / M_hat keeps almost no gain error)."""
    trials = range(2000)
    for src, sd in (("scale", 0.01), ("volume", 0.04)):
        job, truth, sn, _ = observed(
            make_cfg, f"world.mass_source={src}", "world.mass_error=0.01", "T=0.1", trials=trials
        )
        m = given_mass(job, sn, np.asarray(trials), truth.mass)
        assert np.std(m / truth.mass - 1) == pytest.approx(sd, rel=0.05)
    job, truth, sn, _ = observed(
        make_cfg,
        "world.mass_source=ft",
        "world.ft_gain_error=0.01",
        "sensor.force_bias_std=0.1",
        "world.ft_rate_hz=500",
        "T=0.1",
        trials=range(50),
    )
    m = given_mass(job, sn, np.arange(50), truth.mass)
    approx = truth.mass * (1 + sn.units.gain[:, 2]) + sn.bias[:, 2] / G
    np.testing.assert_allclose(m, approx, atol=5 * 0.2 / np.sqrt(250) / G)


def test_told_force_variance_by_hand(make_cfg):
    """sigma_F^2 = sigma_n^2 / n + sigma_b^2 + (sigma_gain^2 + sigma_mass^2) (M g)^2 (datasheet),
    sigma_n^2 / n alone (none); the ideal world gives sigma_n^2 either way."""
    ov = (
        *("world.ft_rate_hz=500", "sensor.force_std=0.15", "sensor.force_bias_std=0.1"),
        *("world.ft_gain_error=0.01", "world.mass_source=scale", "world.mass_error=0.005"),
    )
    job = prepare(resolve(make_cfg(*ov)))
    M = np.array([29.25])
    want = 0.15**2 / 25 + 0.1**2 + (0.01**2 + 0.005**2) * (29.25 * G) ** 2
    assert filtering.told_force_variance(job, M)[0] == pytest.approx(want, rel=1e-14)
    job = prepare(resolve(make_cfg(*ov, "filter.force_uncertainty=none")))
    assert filtering.told_force_variance(job, M)[0] == pytest.approx(0.15**2 / 25, rel=1e-14)
    for fu in ("datasheet", "none"):
        job = prepare(resolve(make_cfg(f"filter.force_uncertainty={fu}")))
        q = filtering.process_noise(job, job.filt, M)[0, 0]
        assert q == job.filt.model.q  # the filter's own model
    job = prepare(resolve(make_cfg("world=paper", "filter=kf")))  # ft: the gain cancels
    n_w = 250
    weigh = np.sqrt(0.15**2 / n_w + 0.1**2) / (29.25 * G)
    want = 0.15**2 / 25 + 0.1**2 + weigh**2 * (29.25 * G) ** 2
    assert filtering.told_force_variance(job, M)[0] == pytest.approx(want, rel=1e-12)


def test_the_camera_sees_the_visible_surface_cm_off_the_cog(make_cfg):
    """world=paper: the camera's centre estimate of a layered cut (a fat cap, a bone) is
    the geometric centre for a box upright, millimetres to a centimetre off the CoG; the
    offset turns with the gripper's tilt; world_camera_bias_cm says how far per trial."""
    job, truth, sn, meas = observed(make_cfg, "world=paper", trials=range(20))
    bias = sensing.camera_bias(sn, truth.fine.cog, truth.target) * 100
    assert 0.3 < bias.mean() < 2.0
    from stbphd_cli.pipeline.truth import bodies

    b = bodies(job, np.array([0]))
    cog = np.zeros((1, 2, 3))
    tilt = np.array([[[0.0, 0.0], [0.0, np.radians(20)]]])
    tgt = b.body.target(cog, tilt, "surface")
    off = b.cuts[0].density_offset
    np.testing.assert_allclose(tgt[0, 0], -off, atol=1e-15)
    R = np.array(
        [
            [np.cos(np.radians(20)), 0, np.sin(np.radians(20))],
            [0, 1, 0],
            [-np.sin(np.radians(20)), 0, np.cos(np.radians(20))],
        ]
    )
    np.testing.assert_allclose(tgt[0, 1], -R @ off, atol=1e-15)


def test_the_paper_world_starts_the_filters_from_the_camera(make_cfg):
    """prior_source=camera: the prior position is the first frame (what the camera sees at
    grasp plus its error), the velocity the gripper's, P0's position block the camera's R;
    the STB-PHD reference starts there too unless reference_init=known (an oracle, flagged)."""
    i = trial_inputs(make_cfg("world=paper"), 0)
    job = i.job
    np.testing.assert_allclose(i.m0[3:], job.v0, atol=1e-15)
    np.testing.assert_allclose(i.P0[:3, :3], i.model.R)
    assert np.linalg.norm(i.m0[:3] - i.truth.cog[0]) > 1e-4  # not the truth
    assert not job.oracle_reference
    assert prepare(resolve(make_cfg("world=paper", "filter.reference_init=known"))).oracle_reference


def test_max_weight_extraction_keeps_the_estimate_through_a_miss(make_cfg):
    """A missed detection drops the heaviest weight to (1 - p_D): threshold extraction
    (w > 0.5) then reports nothing, max_weight the heaviest component still."""
    ov = ("filter=gm_phd", "sensor.p_detect=0.7", "loss=0")
    thr = run_trial(make_cfg(*ov, "filter.extract=threshold"), 0)
    mw = run_trial(make_cfg(*ov, "filter.extract=max_weight"), 0)
    missed = ~thr.meas.detected
    assert (thr.trace.n_est[missed] == 0).any()
    assert (mw.trace.n_est == 1).all()
    assert mw.summary["track_loss"] == 0 and thr.summary["track_loss"] > 0


def test_student_t_errors_have_the_told_covariance_and_heavier_tails(make_cfg):
    """camera_dof = 5: the errors' covariance is R (per unit of noise level), the kurtosis
    far above the Gaussian's 3."""
    job, truth, sn, meas = observed(make_cfg, "world.camera_dof=5", "T=5", trials=range(400))
    z = sn.frame_error[..., 0].ravel() / np.sqrt(sn.R[0, 0])
    assert z.var() == pytest.approx(1.0, rel=0.05)
    assert np.mean(z**4) / z.var() ** 2 > 5


def test_occlusion_lowers_detection_while_the_claws_close(make_cfg):
    spec = resolve(make_cfg("world.occlusion_closing_s=2.0", "world.occluded_detect_factor=0.2"))
    t = np.arange(1, 101)[None] * 0.05
    p = worlds.detect_probability(spec.world, np.array([0.98]), t, None)[0]
    assert (p[:39] == pytest.approx(0.196)) and (p[40:] == 0.98).all()
    tilt = np.zeros((1, 100, 2))
    tilt[0, 70] = [0.0, 95.0]
    p = worlds.detect_probability(
        replace(spec.world, occlusion_tilt_deg=10.0), np.array([0.98]), t, tilt
    )[0]
    assert p[70] == pytest.approx(0.196)


@pytest.mark.parametrize("name", FILTERS.names())
def test_kinematic_prediction_never_uses_the_force(make_cfg, name):
    """filter.prediction=kinematic: scrambling the measured force leaves every estimate
    unchanged (except STB-PHD's, whose physics reference keeps the force by design); the
    force-driven filter's estimates do change."""
    cfg = make_cfg(f"filter={name}", "filter.prediction=kinematic", "loss=0.1")
    i = trial_inputs(cfg, 0)
    truth, meas, filt, model, m0, P0 = i.truth, i.meas, i.filt, i.model, i.m0, i.P0
    assert model.kinematic and not model.B.any()
    a = run_filter(filt, model, meas, m0, P0, np.random.default_rng(1))
    scrambled = replace(meas, force=meas.force * 1.3 + 5.0)
    b = run_filter(filt, model, scrambled, m0, P0, np.random.default_rng(1))
    if name == "stb_phd":
        assert not np.array_equal(a.ref, b.ref)
        return
    np.testing.assert_array_equal(a.est, b.est)
    force_filt, force_model = build_filter(make_cfg(f"filter={name}", "loss=0.1"), truth.mass)
    c = run_filter(force_filt, force_model, meas, m0, P0, np.random.default_rng(1))
    d = run_filter(force_filt, force_model, scrambled, m0, P0, np.random.default_rng(1))
    assert not np.array_equal(c.est, d.est)


def test_a_kinematic_filter_lags_a_force_driven_one_in_an_accelerating_lift(make_cfg):
    """Over a lift accelerating at 5 cm/s^2 the constant-velocity kf has a larger mean error
    than the force-driven kf on the same trials (paired, every one of 10 trials)."""
    ov = ("filter=kf", "gripper.lift_accel_cm_s2=5.0", "loss=0")
    kin = [
        run_trial(make_cfg(*ov, "filter.prediction=kinematic"), t)[3]["mean_error_cm"]
        for t in range(10)
    ]
    frc = [run_trial(make_cfg(*ov), t)[3]["mean_error_cm"] for t in range(10)]
    assert all(k > f for k, f in zip(kin, frc, strict=True))


def test_the_kinematic_default_is_the_plan_peak_acceleration(make_cfg):
    from stbphd_cli.pipeline.spec import plan_accel_scale
    from stbphd_cli.sim.gripper import build_plan

    spec = resolve(make_cfg("filter=kf", "filter.prediction=kinematic"))
    plan = build_plan(spec.gripper, np.zeros(3), 0.02, 5.0, 0.05)
    sigma = plan_accel_scale(spec)
    assert sigma == pytest.approx(np.linalg.norm(plan.a, axis=1).max())
    _, model = build_filter(spec, 29.25)
    np.testing.assert_allclose(model.Q, sigma**2 * model.G @ model.G.T)


def stb(make_cfg, *ov):
    i = trial_inputs(make_cfg("filter=stb_phd", "filter.kl_threshold=0", *ov), 0)
    return i.filt, i.model, i.meas, i.m0, i.P0, i.truth


def test_reference_init_known_starts_the_reference_at_the_given_state(make_cfg):
    """known: the reference is dead reckoning from Table 3's CoG and Table 1's speed (the
    true initial state here); prior: from the filter's noisy prior mean."""
    for init in ("known", "prior"):
        filt, model, meas, m0, P0, truth = stb(make_cfg, f"filter.reference_init={init}")
        tr = run_filter(filt, model, meas, m0, P0)
        x = known_start(resolve(make_cfg())) if init == "known" else m0.copy()
        u_last = np.zeros(3)
        u = control_input(meas.force, model.mass)
        for k in range(meas.available.size):
            u_last = u[k] if meas.available[k] else u_last
            x = model.F @ x + model.G @ u_last
            np.testing.assert_allclose(tr.ref[k], x[:3], atol=1e-12)
    np.testing.assert_allclose(known_start(resolve(make_cfg()))[:3], truth.cog[0], atol=1e-15)


def test_likelihood_reading_uses_R_t_in_the_update_and_never_moves_the_estimate_onto_the_reference(
    make_cfg,
):
    """compensation=likelihood: identical to plain GM-PHD until the first firing step
    (R_t = R before it), then different, and never the reference itself. At gamma = 1 the
    recursion keeps R_t = R, so the likelihood reading is plain GM-PHD and `both` is the
    pseudo-measurement reading (documented in docs/method.md §5a)."""
    plain = None
    for gamma in (0.5, 1.0):
        filt, model, meas, m0, P0, truth = stb(
            make_cfg, "filter.compensation=likelihood", f"gamma={gamma}"
        )
        lik = run_filter(filt, model, meas, m0, P0)
        if plain is None:
            plain_f, _ = build_filter(make_cfg("filter=gm_phd"), truth.mass)
            plain = run_filter(plain_f, model, meas, m0, P0)
        kmax = lik.est.shape[1]
        if gamma == 1.0:
            np.testing.assert_array_equal(lik.est, plain.est[:, :kmax])
            continue
        first = int(np.flatnonzero(lik.compensated)[0])
        np.testing.assert_array_equal(lik.est[: first + 1], plain.est[: first + 1, :kmax])
        assert not np.array_equal(lik.est[first + 2 :], plain.est[first + 2 :, :kmax])
        fired = lik.compensated & (lik.n_est > 0)
        assert np.linalg.norm(lik.first[fired] - lik.ref[fired], axis=1).min() > 0
    both = run_filter(*stb(make_cfg, "filter.compensation=both", "gamma=1")[:5])
    pseudo = run_filter(*stb(make_cfg, "gamma=1")[:5])
    np.testing.assert_array_equal(both.est, pseudo.est)


def test_reweight_scales_weights_by_the_agreement_with_the_reference(make_cfg):
    """reweight=true at the first firing step of a one-component mixture: the mean is the
    pseudo-measurement reading's, the weight exp(-gamma d^2 / 2) times the unweighted one,
    d^2 the reference's Mahalanobis distance under H P H^T + R_t."""
    filt_r, model, meas, m0, P0, truth = stb(make_cfg, "filter.reweight=true", "gamma=0.5")
    filt_p, *_ = stb(make_cfg, "gamma=0.5")
    u = control_input(meas.force, model.mass)
    sr, sp = filt_r.init(m0, P0), filt_p.init(m0, P0)
    for k in range(meas.available.size):
        uk = u[k] if meas.available[k] else None
        prev = sp
        sr, out_r = filt_r.step(sr, uk, meas.observations(k))
        sp, out_p = filt_p.step(sp, uk, meas.observations(k))
        if out_p.compensated and sp.phd.gm.size == 1:
            break
    np.testing.assert_allclose(sr.phd.gm.means, sp.phd.gm.means, atol=1e-15)
    # The pre-correction component of this step: the plain GM-PHD step from the same state.
    pre = filt_p.phd.step(prev.phd, uk, meas.observations(k))[0].gm
    H = model.H
    S = H @ pre.covs[0] @ H.T + sp.R_t  # R_t as this firing step computed it
    y = out_p.ref - H @ pre.means[0]
    w = pre.weights[0] * np.exp(-0.25 * y @ np.linalg.solve(S, y))
    assert sr.phd.gm.weights[0] == pytest.approx(w, rel=1e-9)
    assert sr.phd.gm.weights[0] < sp.phd.gm.weights[0]


def test_reweight_at_gamma_one_can_drop_the_estimate(make_cfg):
    """Weights only shrink, so with full reliance on the model some steps lose the
    estimate where the plain reading keeps one: the cardinality changes."""
    thr = ("world=paper", "filter.extract=threshold")  # max_weight always reports the heaviest
    filt, model, meas, m0, P0, _ = stb(make_cfg, "filter.reweight=true", "gamma=1", *thr)
    rw = run_filter(filt, model, meas, m0, P0)
    filt, model, meas, m0, P0, _ = stb(make_cfg, "gamma=1", *thr)
    plain = run_filter(filt, model, meas, m0, P0)
    assert (rw.n_est == 0).sum() > (plain.n_est == 0).sum()


def test_world_and_reading_key_columns(make_cfg, tmp_path):
    from stbphd_cli.run import job_keys

    cfg = make_cfg("world=paper", "filter.prediction=kinematic", "reading=likelihood")
    keys = job_keys(cfg, prepare(resolve(cfg)))
    assert keys["world"] == "paper" and keys["prediction"] == "kinematic"
    assert keys["compensation"] == "likelihood" and keys["reference_init"] == "prior"
    assert keys["mass_source"] == "ft" and keys["oracle_reference"] is False
    cfg = make_cfg("filter=kf")
    keys = job_keys(cfg, prepare(resolve(cfg)))
    assert keys["world"] == "ideal" and keys["prediction"] == "force" and keys["compensation"] == ""


@pytest.mark.parametrize("dyn", ["fem", "lattice"])
def test_deformable_bodies_take_every_knob(make_cfg, dyn):
    """world=paper with a deformable body: the trial runs on the F/T's fine grid and the
    camera's surface estimate (its visible nodes) is off the CoG."""
    job = prepare(
        resolve(make_cfg(f"dynamics={dyn}", "dynamics.mode=reduced", "world=paper", "T=1"))
    )
    a = run_chunk(job, np.array([0]))
    assert job.s == 25 and np.isfinite(a.est[0, :, 0]).any()
    truth, b = simulate(job, np.array([0]))
    assert np.abs(truth.target - truth.fine.cog).max() > 1e-5
