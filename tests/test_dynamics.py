"""Physics invariants of the point-mass bodies and the paper's discretisation, and the cut's
density: mass preserved, its CoG offset the integral of the density."""

import numpy as np
import pytest

from stbphd_cli.dynamics.point_mass import disturbance_numpy, disturbance_series, draw_disturbance
from stbphd_cli.pipeline import prepare, resolve
from stbphd_cli.pipeline.truth import bodies, simulate
from stbphd_cli.sim.meat import build_meat, cell_centres, cut_geometry, draw_fields, mass_and_volume
from stbphd_cli.units import GRAVITY


def chunk(cfg, trials=(0,)):
    job = prepare(resolve(cfg))
    return job, bodies(job, np.array(trials))


@pytest.mark.parametrize("B,n,J", [(64, 100, 3), (5, 400, 9), (2, 30, 0), (1, 12, 64)])
def test_compiled_disturbance_is_numpys_bit_for_bit(B, n, J):
    """The compiled F_d(t) (B, n, 3) equals numpy's formula (sines of the broadcast
    arguments, np.einsum over the modes) exactly, for any number of modes: the golden runs
    were made with numpy's."""
    rng = np.random.default_rng(J)
    amp = rng.normal(size=(B, J, 3)) * 5.0
    freq, phase = rng.uniform(0.1, 600.0, (B, J)), rng.uniform(0, 2 * np.pi, (B, J))
    t = np.arange(n) * 0.0125
    np.testing.assert_array_equal(
        disturbance_series(amp, freq, phase, t), disturbance_numpy(amp, freq, phase, t)
    )


def test_one_step_is_the_documented_force_law_and_exact_integration(make_cfg):
    """A body's fine step against the module's equations computed here independently: the
    claw force F = M (a_p - g) + k (p + h - r) + c (v_p - v) + F_d(t), with the disturbance
    summed by hand from its amplitudes, frequencies and phases, and the CoG advanced by the
    exact solution of M r'' = F + M g for a force held over the step (scipy's ODE solver,
    not the paper's closed form). Catches a wrong force law, sign, or an Euler step."""
    from scipy.integrate import solve_ivp

    cfg = make_cfg()
    job, b = chunk(cfg)
    body, plan, M, tau = b.body, b.plan, b.cuts[0].mass, 0.05
    fine, extra = body.fine_arrays("cog")
    state = body.start()
    body.advance(state, fine, extra, 0, 37, None, "cog")
    r, v = state[0][0].copy(), state[1][0].copy()
    k = 37
    amp, freq, phase = draw_disturbance(job.spec.dynamics, np.array([M]), 0, np.array([0]))
    t = k * tau
    dist = sum(
        amp[0, j] * (np.sin(2 * np.pi * freq[0, j] * t + phase[0, j]) - np.sin(phase[0, j]))
        for j in range(freq.shape[1])
    )
    hold = b.cuts[0].cog0 - plan.p[0, 0]
    F = (
        M * (plan.a[k] - GRAVITY)
        + body.k[0] * (plan.p[0, k] + hold - r)
        + body.c[0] * (plan.v[k] - v)
        + dist
    )
    body.advance(state, fine, extra, k, k + 1, None, "cog")
    np.testing.assert_allclose(fine.force[0, k], F, rtol=1e-12)
    sol = solve_ivp(
        lambda t, y: np.concatenate([y[3:], F / M + GRAVITY]),
        (0, tau),
        np.concatenate([r, v]),
        rtol=1e-12,
        atol=1e-14,
    )
    np.testing.assert_allclose(fine.cog[0, k + 1], sol.y[:3, -1], atol=1e-12)
    np.testing.assert_allclose(fine.vel[0, k + 1], sol.y[3:, -1], atol=1e-12)
    np.testing.assert_allclose(extra["torque"][0, k], np.cross(r - plan.p[0, k], F), rtol=1e-12)


def test_work_energy_theorem_every_step(make_cfg):
    """Delta (M |v|^2 / 2) equals the work (F + M g) . Delta r of the held force over every
    step: positions, velocities and forces of the trajectory agree with each other
    physically (an integrator that updates r and v inconsistently fails)."""
    job = prepare(resolve(make_cfg("seed=3")))
    truth, _ = simulate(job, np.array([1]))
    M, vel, cog = truth.mass[0], truth.vel[0], truth.cog[0]
    dke = 0.5 * M * (np.sum(vel[1:] ** 2, axis=1) - np.sum(vel[:-1] ** 2, axis=1))
    work = np.einsum("ni,ni->n", truth.force[0] + M * GRAVITY, np.diff(cog, axis=0))
    np.testing.assert_allclose(dke, work, rtol=1e-9, atol=1e-12)


def test_calm_claws_hold_the_cog_at_the_hold_offset(make_cfg):
    """No disturbance: the compliant claws carry the cut along the gripper plan, so after
    the transients the CoG sits at p + h (within the small lag of the spring) and the claw
    force is M (a_p - g), Newton's law for a body moving with the gripper."""
    job = prepare(resolve(make_cfg("dynamics.disturbance_rel=0", "T=10")))
    truth, b = simulate(job, np.array([0]))
    late = slice(150, None)
    hold = b.cuts[0].cog0 - b.plan.p[0, 0]
    offset = truth.cog[0, late] - (truth.grip[0, late] + hold)
    assert np.abs(offset).max() < 2e-3
    expected = truth.mass[0] * (b.plan.a[:-1] - GRAVITY)
    np.testing.assert_allclose(
        truth.force[0, late], expected[late], atol=0.02 * truth.mass[0] * 9.81
    )


def test_trajectory_shape_like_table3(make_cfg):
    """Over T = 5 s the CoG rises ~17 cm and drifts a few cm sideways."""
    truth, _ = simulate(prepare(resolve(make_cfg())), np.array([0]))
    d = (truth.cog[0, -1] - truth.cog[0, 0]) * 100
    assert 15 < d[2] < 19
    assert 0.3 < np.hypot(d[0], d[1]) < 5


@pytest.mark.parametrize("composition", ["smooth", "layered"])
def test_density_preserves_the_mass_and_its_offset_is_the_integral(make_cfg, composition):
    """delta sums to zero over any discretisation (mass preserved); the smooth part has the
    stated std; the CoG offset the cut carries is sum rho x / sum rho on its lumped points
    (the fast tensor-grid kernel against DensityField.relative), and a 41^3 grid agrees
    with the 11^3 lumping to a few mm (the fat cap's and bone's boundaries are where the
    grids differ)."""
    cfg = make_cfg(f"meat.composition={composition}")
    M, V = mass_and_volume(cfg.meat)
    assert M == pytest.approx(975 * 0.03) and V == 0.03
    meat = build_meat(resolve(cfg).meat, 0, 4)
    geo = cut_geometry(resolve(cfg).meat)
    rel = meat.density.relative(geo.points)
    assert abs(rel.sum()) < 1e-9
    m = 1 + rel
    np.testing.assert_allclose(m @ geo.points / m.sum(), meat.density_offset, atol=1e-14)
    pts = cell_centres(geo.dims, 41)
    m41 = 1 + meat.density.relative(pts)
    np.testing.assert_allclose(m41 @ pts / m41.sum(), meat.density_offset, atol=4e-3)
    if composition == "smooth":
        f = draw_fields(resolve(cfg).meat, geo, 0, [4])[0]
        assert np.std(rel) == pytest.approx(f.amplitude, rel=1e-9)
        assert np.linalg.norm(meat.density_offset) < 0.005
    else:  # fat on top (lighter): the CoG sits below the centre by millimetres to a centimetre
        assert -0.015 < meat.density_offset[2] < -0.001


def test_mass_override_resizes_the_cut(make_cfg):
    M, V = mass_and_volume(make_cfg("mass=5.74").meat)
    assert M == 5.74 and V == pytest.approx(5.74 / 975)
    assert mass_and_volume(make_cfg("meat=pork_5_42").meat)[0] == 5.42


def test_same_truth_whatever_the_filter_or_loss(make_cfg):
    a, _ = simulate(prepare(resolve(make_cfg())), np.array([2]))
    ov = ("loss=0.15", "filter=gm_phd", "sensor.force_std=1.0")
    b, _ = simulate(prepare(resolve(make_cfg(*ov))), np.array([2]))
    np.testing.assert_array_equal(a.cog, b.cog)


def test_the_lateral_spline_is_scipys_clamped_spline_cached_or_not(tmp_path, monkeypatch):
    """The plan's lateral path is scipy's clamped CubicSpline to the bit, whether it is built,
    read back from the on-disk cache, or computed without a writable cache."""
    from scipy.interpolate import CubicSpline

    from stbphd_cli.sim.gripper import lateral_spline

    wp, T = np.array([[0.0, 0.0], [0.02, -0.01], [0.05, 0.03], [0.04, 0.0]]), 1.3
    t = np.arange(131) * 0.01
    s = CubicSpline(np.linspace(0.0, T, 4), wp, bc_type="clamped")
    want = {"p": s(t), "v": s(t, 1), "a": s(t, 2)}
    assert np.allclose(want["v"][[0, -1]], 0.0)  # clamped: no lateral speed at the ends
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    built = lateral_spline(wp, T, t)
    assert len(list((tmp_path / "cache" / "stbphd" / "plans").glob("*.npz"))) == 1
    again = lateral_spline(wp, T, t)
    (tmp_path / "file").write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))
    uncached = lateral_spline(wp, T, t)
    for got in (built, again, uncached):
        for k in want:
            assert np.array_equal(got[k], want[k])
    other = lateral_spline(wp * 2, T, t)  # another key, not the cached entry
    assert not np.array_equal(other["p"], want["p"])
