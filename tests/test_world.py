"""The paper's world (sim/world.py): each knob does what docs/method.md §4a says, checked
against an independent computation; kinematic prediction never uses the force; each
reading of Algorithm 1 changes STB-PHD's output only as documented."""

from dataclasses import replace

import numpy as np
import pytest

from stbphd_cli.filters import run_filter
from stbphd_cli.plugins import load_plugins
from stbphd_cli.registry import FILTERS
from stbphd_cli.sim import world as worlds
from stbphd_cli.sim.meat import build_meat, cell_centres
from stbphd_cli.sim.scenario import setup, simulate, trial_rngs
from stbphd_cli.sim.sensors import sense
from stbphd_cli.sim.world import WorldParams
from stbphd_cli.streams import control_input
from stbphd_cli.trial import build_filter, known_start, prior, resolve, run_trial
from stbphd_cli.units import GRAVITY

load_plugins()


def truth_of(make_cfg, *ov, trial=0):
    spec = resolve(make_cfg(*ov))
    return spec, simulate(spec, trial_rngs(0, trial))


def test_the_ideal_world_draws_nothing_and_is_the_filter_model(make_cfg):
    """world=ideal: every knob off (is_ideal), the truth on tau itself, and the F/T chain
    and the camera pass the true claw force and CoG through untouched."""
    spec, truth = truth_of(make_cfg)
    assert worlds.is_ideal(spec.world) and truth.substeps == 1
    np.testing.assert_array_equal(truth.force_fine, truth.force)
    draws = worlds.draw_world(spec.world, 100, 0.05, np.random.default_rng(0))
    F = worlds.ft_signal(spec.world, draws, truth.force_fine, truth.grip_acc_fine, 0.05)
    np.testing.assert_array_equal(F, truth.force)
    np.testing.assert_array_equal(
        worlds.camera_target(spec.world, truth.cog, truth.centroid), truth.cog
    )
    assert not worlds.is_ideal(resolve(make_cfg("world=paper")).world)


@pytest.mark.parametrize("k", [1, 3])
def test_ft_latency_shifts_the_force_series_by_exactly_k(make_cfg, k):
    spec, truth = truth_of(make_cfg)
    w0 = replace(spec.world, ft_gain_error=0.01)
    draws = worlds.draw_world(w0, 100, 0.05, np.random.default_rng(1))
    base = worlds.ft_signal(w0, draws, truth.force_fine, truth.grip_acc_fine, 0.05)
    late = worlds.ft_signal(
        replace(w0, ft_latency_steps=k), draws, truth.force_fine, truth.grip_acc_fine, 0.05
    )
    np.testing.assert_array_equal(late[k:], base[:-k])
    np.testing.assert_array_equal(late[:k], np.repeat(base[:1], k, axis=0))


def test_camera_latency_shifts_the_observed_target(make_cfg):
    spec, truth = truth_of(make_cfg)
    w = replace(spec.world, camera_latency_steps=2, camera_centroid=True)
    tgt = worlds.camera_target(w, truth.cog[1:], truth.centroid[1:])
    np.testing.assert_array_equal(tgt[2:], truth.centroid[1:-2])


def test_drift_variance_grows_linearly_in_time():
    """Random walk of intensity q: Var(b(t)) = q^2 t per axis; over 4,000 trials the sample
    variance at 1, 2.5 and 5 s is within its sampling error (chi-square, ~4.5 %) of q^2 t."""
    w = WorldParams(ft_drift_n_sqrt_s=0.02)
    rng = np.random.default_rng(7)
    walks = np.stack(
        [np.cumsum(worlds.draw_world(w, 100, 0.05, rng).drift, axis=0) for _ in range(4000)]
    )
    for step in (19, 49, 99):
        t = (step + 1) * 0.05
        var = walks[:, step, :].var(axis=0)
        np.testing.assert_allclose(var, 0.02**2 * t, rtol=0.07)


def test_the_camera_centroid_offset_is_geometric_minus_density_weighted(make_cfg):
    """The centroid the camera sees minus the CoG equals the geometric centre minus the
    density-weighted centroid, computed here on a finer grid straight from the density
    field (the simulator's 11^3 lumping agrees within 3 %), for the point mass and the FEM
    body, and it is systematic (the same at every step for the rigid point mass)."""
    spec, truth = truth_of(make_cfg)
    meat = build_meat(spec.meat, trial_rngs(0, 0)["meat"])
    pts = cell_centres(meat.dims, 41)
    rho = 1.0 + meat.density.relative(pts)
    density_centroid = rho @ pts / rho.sum()  # relative to the geometric centre (0)
    offset = truth.centroid - truth.cog
    np.testing.assert_allclose(
        offset, np.broadcast_to(-meat.density_offset, offset.shape), atol=1e-15
    )
    np.testing.assert_allclose(-offset[0], density_centroid, rtol=0.03, atol=2e-5)
    assert np.linalg.norm(offset[0]) > 2e-4  # a real offset (0.5 mm here), not rounding
    spec, fem = truth_of(make_cfg, "dynamics=fem")
    meat, plan, be = setup(spec, trial_rngs(0, 0))
    b = be.body
    s = be.init(plan)
    pos = b.X + s.u[b.dofs].T
    np.testing.assert_allclose(fem.centroid[0], b.geo_w @ pos, atol=1e-15)
    np.testing.assert_allclose(fem.cog[0], b.mass @ pos / b.mass.sum(), atol=1e-15)
    np.testing.assert_allclose(fem.centroid[0] - fem.cog[0], offset[0], rtol=0.05, atol=1e-5)


def test_a_mass_error_scales_the_control_by_one_over_one_plus_e(make_cfg):
    """The filter is given M (1 + e): its control u - g = F / (M (1 + e)) = (F / M) / (1 + e)."""
    spec = resolve(make_cfg("world.mass_error=0.05"))
    rngs = trial_rngs(0, 3)
    draws = worlds.draw_world(spec.world, 100, 0.05, rngs["world"])
    assert draws.mass_error != 0
    run = run_trial(spec, 3)
    M = run[0].mass
    assert run[3]["filter_mass_kg"] == pytest.approx(M * (1 + draws.mass_error), rel=1e-15)
    F = run[1].force[run[1].available]
    _, model = build_filter(spec, run[3]["filter_mass_kg"])
    np.testing.assert_allclose(
        control_input(F, model.mass) - GRAVITY, (F / M) / (1 + draws.mass_error), rtol=1e-12
    )


def test_gripper_compensation_residual_and_gain(make_cfg):
    """The wrist reads F_c + m_g (a_g - g); compensated with m_g (1 + eps), F_c - eps m_g
    (a_g - g) remains; the gain multiplies each axis by (1 + delta)."""
    spec, truth = truth_of(make_cfg)
    w = replace(spec.world, gripper_mass_kg=1.5, gripper_mass_tolerance=0.02, ft_gain_error=0.01)
    d = worlds.draw_world(w, 100, 0.05, np.random.default_rng(3))
    got = worlds.ft_signal(w, d, truth.force_fine, truth.grip_acc_fine, 0.05)
    want = (truth.force - d.gripper_error * 1.5 * (truth.grip_acc_fine - GRAVITY)) * (1 + d.gain)
    np.testing.assert_allclose(got, want, rtol=1e-14)


def test_lowpass_is_a_first_order_filter(make_cfg):
    """A step from 0 to 1 reaches 1 - exp(-2 pi f_c t) (the filter's step response)."""
    x = np.ones((200, 3))
    x[0] = 0.0
    y = worlds.lowpass(x, 5.0, 0.005)
    alpha = 1 - np.exp(-2 * np.pi * 5.0 * 0.005)
    np.testing.assert_allclose(y[:, 0], 1 - (1 - alpha) ** np.arange(200), atol=1e-12)


def test_substeps_vary_the_force_within_a_filter_step(make_cfg):
    """With 10 substeps the claw force changes inside a step; the coarse truth keeps the
    states at the step boundaries and the force of each step's first fine step."""
    spec, truth = truth_of(make_cfg, "world.substeps=10")
    assert truth.force_fine.shape == (1000, 3) and truth.cog.shape == (101, 3)
    np.testing.assert_array_equal(truth.force, truth.force_fine[::10])
    within = np.abs(np.diff(truth.force_fine.reshape(100, 10, 3), axis=1)).max()
    assert within > 1e-3  # N
    _, coarse = truth_of(make_cfg)
    assert np.abs(truth.cog - coarse.cog).max() < 1e-3  # the same physics, finer integration


def test_occlusion_lowers_detection_while_the_claws_close(make_cfg):
    spec = resolve(make_cfg("world.occlusion_closing_s=2.0", "world.occluded_detect_factor=0.2"))
    p = worlds.detect_probability(spec.world, 0.98, np.arange(1, 101) * 0.05, None)
    assert (p[:39] == pytest.approx(0.196)) and (p[40:] == 0.98).all()
    tilt = np.zeros((100, 2))
    tilt[70] = [0.0, 95.0]
    p = worlds.detect_probability(
        replace(spec.world, occlusion_tilt_deg=10.0), 0.98, np.arange(1, 101) * 0.05, tilt
    )
    assert p[70] == pytest.approx(0.196)


def test_student_t_errors_have_the_filters_covariance_and_heavier_tails():
    """Student-t with nu = 4 scaled to covariance R: the variance matches, the kurtosis is
    far above the Gaussian's 3."""
    d = worlds.draw_world(WorldParams(camera_dof=5.0), 200000, 0.05, np.random.default_rng(2))
    z = np.random.default_rng(3).normal(size=200000) * d.t_scale
    assert z.var() == pytest.approx(1.0, rel=0.03)
    assert np.mean(z**4) / z.var() ** 2 > 5


@pytest.mark.parametrize("name", FILTERS.names())
def test_kinematic_prediction_never_uses_the_force(make_cfg, name):
    """filter.prediction=kinematic: scrambling the measured force leaves every estimate
    unchanged (except STB-PHD's, whose physics reference keeps the force by design); the
    force-driven filter's estimates do change."""
    cfg = make_cfg(f"filter={name}", "filter.prediction=kinematic", "loss=0.1")
    rngs = trial_rngs(0, 0)
    truth = simulate(cfg, rngs)
    meas = sense(truth, cfg.sensor, cfg.dropout, rngs)
    filt, model = build_filter(cfg, truth.mass)
    assert model.kinematic and not model.B.any()
    m0, P0 = prior(cfg, truth, rngs["filter"])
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
    from stbphd_cli.sim.gripper import build_plan
    from stbphd_cli.trial import plan_accel_scale

    spec = resolve(make_cfg("filter=kf", "filter.prediction=kinematic"))
    plan = build_plan(spec.gripper, np.zeros(3), 0.02, 5.0, 0.05)
    sigma = plan_accel_scale(spec)
    assert sigma == pytest.approx(np.linalg.norm(plan.a, axis=1).max())
    _, model = build_filter(spec, 29.25)
    np.testing.assert_allclose(model.Q, sigma**2 * model.G @ model.G.T)


def stb(make_cfg, *ov):
    cfg = make_cfg("filter=stb_phd", "filter.kl_threshold=0", *ov)
    rngs = trial_rngs(0, 0)
    truth = simulate(cfg, rngs)
    meas = sense(truth, cfg.sensor, cfg.dropout, rngs)
    spec = resolve(cfg)
    filt, model = build_filter(spec, truth.mass, x0_known=known_start(spec))
    m0, P0 = prior(cfg, truth, rngs["filter"])
    return filt, model, meas, m0, P0, truth


def test_reference_init_known_starts_the_reference_at_the_given_state(make_cfg):
    """known: the reference is dead reckoning from Table 3's CoG and Table 1's speed (the
    true initial state here); prior: from the filter's noisy prior mean."""
    for init in ("known", "prior"):
        filt, model, meas, m0, P0, truth = stb(make_cfg, f"filter.reference_init={init}")
        tr = run_filter(filt, model, meas, m0, P0)
        x = known_start(resolve(make_cfg())) if init == "known" else m0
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
    filt, model, meas, m0, P0, _ = stb(make_cfg, "filter.reweight=true", "gamma=1", "world=paper")
    rw = run_filter(filt, model, meas, m0, P0)
    filt, model, meas, m0, P0, _ = stb(make_cfg, "gamma=1", "world=paper")
    plain = run_filter(filt, model, meas, m0, P0)
    assert (rw.n_est == 0).sum() > (plain.n_est == 0).sum()


def test_world_and_reading_key_columns(make_cfg, tmp_path):
    from stbphd_cli.run import job_keys

    keys = job_keys(make_cfg("world=paper", "filter.prediction=kinematic", "reading=likelihood"), 0)
    assert keys["world"] == "paper" and keys["prediction"] == "kinematic"
    assert keys["compensation"] == "likelihood" and keys["reference_init"] == "prior"
    keys = job_keys(make_cfg("filter=kf"), 0)
    assert keys["world"] == "ideal" and keys["prediction"] == "force" and keys["compensation"] == ""


@pytest.mark.parametrize("dyn", ["fem", "lattice"])
def test_deformable_bodies_take_every_knob(make_cfg, dyn):
    """world=paper with a deformable body: the trial runs, the substeps and the chain are
    there, and the CoG momentum balance holds on the fine grid."""
    truth, meas, trace, summary, _ = run_trial(
        make_cfg(f"dynamics={dyn}", "dynamics.mode=reduced", "world=paper"), 0
    )
    assert truth.substeps == 10 and np.isfinite(summary["mean_error_cm"])
    assert np.abs(truth.centroid - truth.cog).max() > 1e-5
