"""FEM body: the physics invariants (issue 3, first part)."""

from types import SimpleNamespace

import numpy as np
import pytest

from stbphd_cli.dynamics.fem import Fem
from stbphd_cli.pipeline import prepare, resolve
from stbphd_cli.pipeline.single import run_trial
from stbphd_cli.pipeline.truth import bodies, simulate
from stbphd_cli.sim.meat import build_meat
from stbphd_cli.units import GRAVITY


def fem_truth(make_cfg, *ov, trial=0):
    """Trial `trial`'s FEM body, its open-loop truth (per-trial arrays) and its plan."""
    job = prepare(resolve(make_cfg("dynamics=fem", *ov)))
    t, b = simulate(job, np.array([trial]))
    truth = SimpleNamespace(
        cog=t.cog[0], vel=t.vel[0], force=t.force[0], torque=t.torque[0], mass=t.mass[0]
    )
    return b.body.bodies[0], truth, b.body.plans[0]


def test_momentum_balance_every_step(make_cfg):
    """M (v_c+ - v_c) / tau = F_claws + M g: internal (elastic, damping) forces cancel."""
    backend, truth, _ = fem_truth(make_cfg)
    M = truth.mass
    lhs = M * np.diff(truth.vel, axis=0) / 0.05
    np.testing.assert_allclose(lhs, truth.force + M * GRAVITY, atol=1e-8 * M * 9.81)


def test_mass_is_preserved_by_the_density_perturbation(make_cfg):
    backend, truth, _ = fem_truth(make_cfg)
    assert backend.body.mass.sum() == pytest.approx(truth.mass, rel=1e-12)
    assert backend.body.mass.std() > 0  # the perturbation is there


def test_at_rest_the_claws_carry_the_weight(make_cfg):
    """The static grasp: claw reaction = -M g (the body starts in equilibrium)."""
    backend, truth, plan = fem_truth(make_cfg)
    s = backend.init(plan)
    b = backend.body
    a = backend.anchors(plan, 0, None)
    f = b.Kc @ (a - s.u)
    F = np.array([f[b.dofs[d]].sum() for d in range(3)])
    np.testing.assert_allclose(F, -truth.mass * GRAVITY, atol=1e-9 * truth.mass * 9.81)


def test_without_gravity_the_body_follows_the_claws_rigidly(make_cfg):
    backend, truth, plan = fem_truth(make_cfg, "dynamics.gravity=false")
    s = backend.init(plan)
    for _ in range(100):
        s = backend.step(s, plan)
    U = s.u[backend.body.dofs].T
    spread = np.abs(U - U.mean(axis=0)).max()
    moved = np.linalg.norm(plan.p[100] - plan.p[0])
    assert moved > 0.1 and spread < 1e-4 * moved


def test_fem_trial_writes_the_same_outputs(make_cfg):
    """A FEM trial produces exactly the summary keys and per-step series of a point-mass
    trial, every metric finite, the lift of the plan (15-19 cm), a filter that tracks the
    deformable body's CoG (d-bar < 1.5 cm), and the F/T force of the body, not of a point
    mass: catches a backend that drops outputs or returns the point-mass truth."""
    fem = run_trial(make_cfg("dynamics=fem", "trials=1"), 0)
    pm = run_trial(make_cfg("trials=1"), 0)
    truth, meas, trace, summary, per_step = fem
    assert set(summary) == set(pm[3]) and set(per_step) == set(pm[4])
    for k, v in per_step.items():
        assert v.shape == pm[4][k].shape, k
    metrics = ("ospa_pct", "atcd_pct", "mean_error_cm", "rmse_cm", "nees", "set_distance_pct")
    assert all(np.isfinite(summary[m]) for m in metrics)
    assert 15 < (truth.cog[-1, 2] - truth.cog[0, 2]) * 100 < 19
    assert summary["mean_error_cm"] < 1.5
    M = truth.mass
    np.testing.assert_allclose(
        M * np.diff(truth.vel, axis=0) / 0.05, truth.force + M * GRAVITY, atol=1e-8 * M * 9.81
    )
    assert np.abs(truth.force - pm[0].force).max() > 1e-3  # a different body, not a copy


def uniaxial_modulus(cls, meat, n=5):
    """Effective Young's modulus of a unit-strain stretch of the body along x: E = 2 W / (eps^2 V)
    with the lateral faces free (energy minimised over the interior and lateral dofs)."""
    import scipy.sparse.linalg as sla

    from stbphd_cli.dynamics.fem import box_mesh

    mesh = box_mesh(np.ones(3), np.zeros(3), n)
    K, dofs = cls.stiffness(mesh, meat)
    X = mesh.p.T
    eps = 1e-3
    xdof = dofs[0]
    fixed = np.concatenate([xdof[np.isclose(X[:, 0], -0.5)], xdof[np.isclose(X[:, 0], 0.5)]])
    # pin rigid motions: one node's y, z and a second node's z, y
    corner = int(np.argmin(np.linalg.norm(X - [-0.5, -0.5, -0.5], axis=1)))
    other = int(np.argmin(np.linalg.norm(X - [-0.5, 0.5, -0.5], axis=1)))
    third = int(np.argmin(np.linalg.norm(X - [-0.5, -0.5, 0.5], axis=1)))
    fixed = np.unique(
        np.concatenate([fixed, [dofs[1, corner], dofs[2, corner], dofs[2, other], dofs[1, third]]])
    )
    u = np.zeros(K.shape[0])
    u[xdof] = eps * X[:, 0]
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    Kff = K[free][:, free].tocsc()
    u[free] = sla.spsolve(Kff, -K[free][:, fixed] @ u[fixed])
    W = 0.5 * u @ (K @ u)
    return 2 * W / eps**2


@pytest.mark.parametrize("name", ["fem", "lattice"])
def test_uniaxial_stiffness_matches_E(make_cfg, name):
    """A stretched cube: the FEM gives E (nu = 0.45 locks the coarse linear hexahedra
    somewhat: within 10 %); the 18-neighbour lattice gives E with nu = 0.25 (within 10 %)."""
    from stbphd_cli.dynamics.fem import Lattice

    cfg = make_cfg("dynamics=" + name)
    meat = build_meat(resolve(cfg).meat, 0, 0)
    cls = Fem if name == "fem" else Lattice
    assert uniaxial_modulus(cls, meat) == pytest.approx(meat.E, rel=0.10)


def test_lattice_trial_runs_end_to_end(make_cfg):
    truth, meas, trace, summary, per_step = run_trial(make_cfg("dynamics=lattice"), 0)
    assert np.isfinite(summary["ospa_pct"])
    M = truth.mass
    np.testing.assert_allclose(
        M * np.diff(truth.vel, axis=0) / 0.05, truth.force + M * GRAVITY, atol=1e-8 * M * 9.81
    )


def hanging_column_sag(n_side: int, n_len: int, meat, L=0.3, a=0.05):
    """Tip sag of a column of length L, its top face clamped, under its own weight."""
    import scipy.sparse.linalg as sla
    from skfem import MeshHex

    mesh = MeshHex.init_tensor(
        np.linspace(0, a, n_side), np.linspace(0, a, n_side), np.linspace(-L, 0, n_len)
    )
    K, dofs = Fem.stiffness(mesh, meat)
    X = mesh.p.T
    rho = 975.0
    cells = mesh.t.T
    vol = a * a * L / cells.shape[0]
    m = np.zeros(X.shape[0])
    np.add.at(m, cells.ravel(), rho * vol / 8)
    f = np.zeros(K.shape[0])
    f[dofs[2]] = -9.81 * m
    fixed = dofs[:, np.isclose(X[:, 2], 0.0)].ravel()
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    u = np.zeros(K.shape[0])
    u[free] = sla.spsolve(K[free][:, free].tocsc(), f[free])
    bottom = np.isclose(X[:, 2], -L)
    return -u[dofs[2, bottom]].mean(), rho * 9.81 * L**2 / (2 * meat.E)


def test_hanging_column_sag_matches_rho_g_L2_over_2E_and_converges(make_cfg):
    """delta = rho g L^2 / (2E) for a bar under its own weight (1-D theory; the clamped top
    restrains the Poisson contraction there, so 3-D differs by a few per cent)."""
    meat = build_meat(resolve(make_cfg()).meat, 0, 0)
    errs = []
    for n_len in (4, 7, 13):
        sag, theory = hanging_column_sag(3, n_len, meat)
        errs.append(abs(sag / theory - 1))
    assert errs[-1] < 0.08
    assert errs[0] > errs[1] > errs[2] or errs[-1] < 0.02  # converges under refinement


def test_stiffness_is_cached_and_reused(make_cfg, tmp_path):
    cfg = make_cfg("dynamics=fem", f"dynamics.cache_dir={tmp_path}")
    meat = build_meat(resolve(cfg).meat, 0, 0)
    from stbphd_cli.dynamics.fem import box_mesh

    mesh = box_mesh(meat.dims, meat.centre0, 5)
    cfg.dynamics.nodes = 5
    K1, _ = Fem.cached_stiffness(mesh, meat, cfg.dynamics)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    K2, _ = Fem.cached_stiffness(mesh, meat, cfg.dynamics)
    assert (K1 != K2).nnz == 0 and (K1 != Fem.stiffness(mesh, meat)[0]).nnz == 0


def test_reduced_model_agrees_with_the_full_solve(make_cfg):
    """Modes + static correction vs backward Euler on every dof, same body and plan: CoG
    within 0.01 mm and claw force within 0.1 % of M g over the whole trial (measured: 1.9 um,
    0.165 N of 287 N at 9^3 nodes; the difference is the full solve's first-order time
    stepping, the reduced model integrates each mode exactly)."""
    _, full, _ = fem_truth(make_cfg)
    _, red, _ = fem_truth(make_cfg, "dynamics.mode=reduced", "dynamics.modes=10")
    M = full.mass
    assert np.abs(red.cog - full.cog).max() < 1e-5
    assert np.abs(red.force - full.force).max() < 1e-3 * M * 9.81
    assert np.abs(red.torque - full.torque).max() < 1e-3 * M * 9.81 * 0.1


def test_ritz_vector_basis_equals_the_eigenvector_basis(make_cfg):
    """The default reference basis (load-dependent Ritz vectors, a few block solves) gives
    the trajectory of the exact lowest modes (shift-invert Lanczos): measured at 9^3, CoG
    within 7e-12 m and claw force within 2e-5 N; the lowest frequencies agree to 0.1 % --
    with jittered claws: six evenly spaced nominal claws make the body symmetric, and a mode
    the loads cannot excite (the 6th here) is rightly absent from their Ritz space while the
    trajectory still agrees."""
    for claws in ("true", "false"):
        ov = ("dynamics.mode=reduced", "dynamics.cache_dir=null", f"dynamics.move_claws={claws}")
        b_eig, eig, _ = fem_truth(make_cfg, *ov, "dynamics.basis=eigen")
        b_rtz, rtz, _ = fem_truth(make_cfg, *ov, "dynamics.basis=ritz")
        assert np.abs(rtz.cog - eig.cog).max() < 1e-9
        assert np.abs(rtz.force - eig.force).max() < 1e-3
        n = 6 if claws == "true" else 5
        np.testing.assert_allclose(b_rtz.reduced.omega[:n], b_eig.reduced.omega[:n], rtol=1e-3)


def test_ritz_vectors_are_mass_orthonormal_and_span_the_static_response():
    import scipy.sparse as sp

    from stbphd_cli.dynamics.reduced import ritz_vectors
    from stbphd_cli.dynamics.sparse import factorize

    rng = np.random.default_rng(0)
    A = sp.random(200, 200, density=0.05, random_state=2)
    K = (A @ A.T + sp.eye(200)).tocsc()
    m = rng.uniform(0.5, 2.0, 200)
    G = rng.normal(size=(200, 4))
    V = ritz_vectors(factorize(K, prefer_cholmod=False), m, G, 12)
    assert V.shape == (200, 12)
    np.testing.assert_allclose(V.T @ (m[:, None] * V), np.eye(12), atol=1e-10)
    x = sp.linalg.spsolve(K, G)  # K^-1 G lies in the first block
    coef = V.T @ (m[:, None] * x)
    np.testing.assert_allclose(V @ coef, x, atol=1e-10 * np.abs(x).max())


def test_reduced_mode_refuses_a_tilting_gripper(make_cfg):
    backend, truth, plan = fem_truth(make_cfg, "dynamics.mode=reduced")
    s = backend.init(plan)
    with pytest.raises(ValueError, match="mode=full"):
        backend.step(s, plan, np.array([0.1, 0.0]))


def test_cholmod_and_superlu_give_the_same_solution():
    import scipy.sparse as sp

    from stbphd_cli.dynamics.sparse import factorize, have_cholmod

    if not have_cholmod():
        pytest.skip("CHOLMOD not installed (make cholmod)")
    rng = np.random.default_rng(0)
    A = sp.random(300, 300, density=0.02, random_state=1)
    A = (A @ A.T + sp.eye(300)).tocsc()
    b = rng.normal(size=(300, 3))
    np.testing.assert_allclose(
        factorize(A)(b), factorize(A, prefer_cholmod=False)(b), rtol=1e-10, atol=1e-12
    )


def test_every_available_solver_solves_the_projects_own_matrix(make_cfg):
    """K + K_c of a 7^3 body with its claws (SPD, 1,029 DOF) and 24 right-hand sides: each
    solver this install has (CHOLMOD, PARDISO, tuned SuperLU) against scipy's default
    SuperLU, and its residual; `make` installs PARDISO (the fem extra), so the solver a
    pip-only user gets is the tested one."""
    from scipy.sparse.linalg import splu

    from stbphd_cli.dynamics import sparse

    backend, truth, plan = fem_truth(make_cfg, "dynamics.nodes=7")
    A = backend.body.KKc
    b = np.random.default_rng(1).normal(size=(A.shape[0], 24))
    want = splu(A.tocsc()).solve(b)
    have = sparse.available()
    assert "splu" in have and ("pardiso" in have) == sparse.have_pardiso()
    for name in have:
        x = sparse.factorize(A, solver=name)(b)
        assert x.shape == b.shape
        np.testing.assert_allclose(x, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
        assert np.abs(A @ x - b).max() < 1e-9 * np.abs(b).max(), name
        x1 = sparse.factorize(A, solver=name)(b[:, 0])
        assert x1.shape == (A.shape[0],)
    with pytest.raises(ValueError, match="solver='magic'"):
        sparse.factorize(A, solver="magic")


def test_claws_stay_nominal_unless_they_move(make_cfg):
    """dynamics.move_claws=false (the default): the body's claw footprints at the nominal
    angles in every trial, so K + K_c is the same matrix and factorised once per job; true:
    at each trial's jittered contact points."""
    KKc = {}
    for move in ("false", "true"):
        cfg = make_cfg("dynamics=fem", "dynamics.nodes=7", f"dynamics.move_claws={move}")
        job = prepare(resolve(cfg))
        KKc[move] = [bodies(job, np.array([t])).body.bodies[0].body.KKc for t in (0, 1)]
    assert (KKc["false"][0] != KKc["false"][1]).nnz == 0
    assert (KKc["true"][0] != KKc["true"][1]).nnz > 0


def test_scattered_element_stiffness_equals_scikit_fem_assembly(make_cfg):
    from skfem import Basis, ElementHex1, ElementVector, asm
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    from stbphd_cli.dynamics.fem import box_mesh

    meat = build_meat(resolve(make_cfg()).meat, 0, 0)
    mesh = box_mesh(np.array([0.3, 0.2, 0.1]), np.array([0.1, 0.2, 0.3]), 5)
    K, _ = Fem.stiffness(mesh, meat)
    ref = asm(
        linear_elasticity(*lame_parameters(meat.E, meat.nu)),
        Basis(mesh, ElementVector(ElementHex1()), intorder=2),
    )
    assert abs(K - ref).max() < 1e-9 * abs(ref).max()


def test_irregular_cut_runs_and_keeps_the_invariants(make_cfg):
    """A seeded smooth blob voxelised: its volume is the spec's within 10 %, the claws carry
    M g at rest, and the CoG momentum balance holds along the trial."""
    backend, truth, plan = fem_truth(make_cfg, "meat.shape=blob", "dynamics.nodes=11")
    b = backend.body
    assert backend.meat.shape.kind == "blob"
    M = truth.mass
    np.testing.assert_allclose(
        M * np.diff(truth.vel, axis=0) / 0.05, truth.force + M * GRAVITY, atol=1e-8 * M * 9.81
    )
    s = backend.init(plan)
    f = b.Kc @ (backend.anchors(plan, 0, None) - s.u)
    F = np.array([f[b.dofs[d]].sum() for d in range(3)])
    np.testing.assert_allclose(F, -M * GRAVITY, atol=1e-9 * M * 9.81)


def test_blob_volume_matches_the_spec(make_cfg):
    from stbphd_cli.dynamics.fem import body_mesh

    meat = build_meat(resolve(make_cfg("meat.shape=blob")).meat, 0, 3)
    mesh = body_mesh(meat, 0, 0.01)
    X = mesh.p.T
    cell = X[mesh.t[:, 0]]
    vol = np.prod(cell.max(axis=0) - cell.min(axis=0)) * mesh.t.shape[1]
    assert vol == pytest.approx(meat.volume, rel=0.10)


def test_element_count_grows_with_volume_at_fixed_element_size(make_cfg):
    from stbphd_cli.dynamics.fem import body_mesh

    counts = []
    for preset in ("sim_v020", "sim_v030", "sim_v045"):
        meat = build_meat(resolve(make_cfg(f"meat={preset}")).meat, 0, 0)
        counts.append(body_mesh(meat, 0, 0.02).t.shape[1])
    assert counts[0] < counts[1] < counts[2]
    # ~ proportional to volume (0.02 : 0.03 : 0.045), up to the rounding of the grid.
    assert counts[2] / counts[0] == pytest.approx(0.045 / 0.02, rel=0.35)


@pytest.mark.parametrize(
    "flags, expected",
    [
        ("fpu sse2 avx avx2 fma avx512f avx512bw avx512vl avx512dq", "SkylakeX"),
        ("fpu sse2 avx avx2 fma", "Haswell"),
        ("fpu sse2 sse3", None),
    ],
)
def test_openblas_kernel_family_from_cpu_flags(tmp_path, monkeypatch, flags, expected):
    import platform

    from stbphd_cli.dynamics.sparse import openblas_coretype

    monkeypatch.setattr(platform, "system", lambda: "Linux")
    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    f = tmp_path / "cpuinfo"
    f.write_text(f"processor\t: 0\nmodel\t\t: 207\nflags\t\t: {flags}\n")
    assert openblas_coretype(str(f)) == expected
    assert openblas_coretype(str(tmp_path / "missing")) is None
