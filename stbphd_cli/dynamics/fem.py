"""Linear-elastic FEM body of the meat cut (paper Section 3.1: Hooke's law with E, nu), with
a full implicit solve (`mode: full`, the reference) or the reduced-order model of
reduced.py (`mode: reduced`, for sweeps; the paper's 31^3 body). Choices in docs/method.md §9.

- Mesh: a box of `nodes`^3 nodes, or the voxelised blob of `meat.shape=blob` (hexahedra,
  scikit-fem ElementHex1, 2x2x2 Gauss points, exact on a box). K from scikit-fem's
  linear_elasticity with the Lame parameters of (E, nu).
- Mass: lumped, m_i = sum over the 8 elements around node i of (rho0 + delta_rho_e) V_e / 8,
  delta_rho the seeded zero-sum perturbation of meat.py at element centres (mass preserved).
- Damping: stiffness-proportional C = beta K (beta = 2 zeta / omega_1 from `damping_ratio` at
  the claw-support frequency), an internal force: it cannot change the momentum.
- Claws: each claw is a circular footprint of radius `claw_radius_cm` on the side face its
  contact point lies on; every surface node inside is tied to a point moving rigidly with
  the gripper (position p(t), tilt) by a spring of stiffness k_claw * (tributary area /
  footprint area), so the coupling is set by the physical patch, not by how many nodes fall
  in it. The claw wrench is what the springs apply to the body.
- Time stepping: backward Euler on u (displacement), v,
      (M / tau + C + tau (K + K_c)) v+ = M v / tau - (K + K_c) u + K_c a+ + f_g,  u+ = u + tau v+,
  one sparse factorisation per body (sparse.py: CHOLMOD if installed, else splu). Because K and C
  annihilate rigid translations, sum_i of the internal forces is zero and the CoG obeys
  M (v_c+ - v_c) / tau = F_claws+ + M g exactly (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple, Optional

import numpy as np

from stbphd_cli.dynamics import reduced as rd
from stbphd_cli.dynamics import tilt_matrix
from stbphd_cli.dynamics.chunked import PerTrial
from stbphd_cli.dynamics.sparse import factorize
from stbphd_cli.fields import param
from stbphd_cli.registry import DYNAMICS
from stbphd_cli.sim.gripper import GripperPlan
from stbphd_cli.sim.meat import MeatCut
from stbphd_cli.threads import big_solves
from stbphd_cli.units import GRAVITY, from_cm

if TYPE_CHECKING:  # scipy is imported where it is used: a point-mass run never loads it
    import scipy.sparse as sp


def claws_of(meat: MeatCut, params) -> np.ndarray:
    """Where the body's claw footprints sit (n, 3): the trial's jittered contact points
    with dynamics.move_claws, else the nominal ones (the same in every trial of a job)."""
    if params.move_claws or meat.nominal_claws is None:
        return meat.claws
    return meat.nominal_claws


def shape_key(meat: MeatCut) -> str:
    sh = meat.shape
    parts = [sh.kind, *(np.round(a, 12).tolist() for a in (sh.half, sh.k, sh.phi)), sh.eps]
    return ":".join(map(str, parts))


_FACTORS: dict = {}  # in-process cache of the K + K_c factorisation (see Fem.reference)


@dataclass
class FemParams:
    name: str = "fem"
    nodes: int = param(
        9, ge=3, le=31, doc="nodes per side of the bounding box (the paper's body: 31)"
    )
    element_size_cm: Optional[float] = param(
        None,
        ge=0.5,
        le=50,
        nullable=True,
        unit="cm",
        doc="fixed voxel size instead: element count grows with volume (0.5 cm: ~40 nodes a "
        "side of a 20 cm cut)",
    )
    claw_radius_cm: float = param(3.0, gt=0, le=50, unit="cm")
    claw_stiffness_n_m: float = param(
        2.0e4, gt=0, le=1e9, unit="N/m", doc="per claw, spread over its footprint"
    )
    damping_ratio: float = param(0.7, ge=0, le=100, doc="of the claw-support mode, via C = beta K")
    gravity: bool = True
    cache_dir: Optional[str] = (
        "outputs/cache"  # assembled stiffness, reused across trials; null: off
    )
    mode: str = param(
        "full",
        choices=("full", "reduced"),
        doc="full: implicit solve of every dof; reduced: modes + static correction",
    )
    move_claws: bool = param(
        False,
        doc="true: each trial's claws at its jittered angles (meat.claw_jitter_deg), one "
        "factorisation of K + K_c per trial; false: at the nominal angles in every trial, "
        "K + K_c factorised once per job (docs/method.md §9)",
    )
    modes: int = param(10, ge=1, le=500, doc="fixed-claw modes kept in the reduced model")
    basis: str = param(
        "ritz",
        choices=("ritz", "eigen"),
        doc="reference basis: ritz (2 x modes load-dependent Ritz vectors) or eigen (exact modes)",
    )


@dataclass(frozen=True)
class FemBody:
    X: np.ndarray  # (N, 3) node positions at grasp (world)
    mass: np.ndarray  # (N,) lumped masses
    dofs: np.ndarray  # (3, N) dof index of component d at node i
    K: sp.csr_matrix
    C: sp.csr_matrix
    Kc: sp.csr_matrix  # claw springs, diagonal
    claw_nodes: list  # per claw: node indices
    solve: object  # x = solve(b) for the backward-Euler system matrix
    m_dof: np.ndarray  # (3N,) the lumped mass of each dof
    KKc: sp.csr_matrix  # K + K_c
    geo_w: np.ndarray  # (N,) each node's share of the volume: weights of the geometric centroid
    vis_w: np.ndarray  # (N,) the topmost node of each column of the mesh, uniform weights
    half_height: float  # half the body's vertical extent at grasp (m)


class View(NamedTuple):
    """What the pipeline reads of a body's state: step k, time t, CoG r (3,), its velocity
    v (3,), and the claw force and torque (3,) applied over the step that led here."""

    k: int
    t: float
    r: np.ndarray
    v: np.ndarray
    force: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class FemState:
    """Nodal displacement u and velocity w (3N,) -- or, in reduced mode, u holds the
    ReducedState and w is None -- plus the PointMassState view (CoG r, its velocity v, claw
    wrench) the scenario reads."""

    u: np.ndarray
    w: np.ndarray
    view: View
    centroid: np.ndarray  # (3,) the geometric centroid of the deformed body
    surface: np.ndarray  # (3,) a depth camera's centre estimate (meat.surface_offset)

    @property
    def v(self):
        return self.view.v

    @property
    def k(self) -> int:
        return self.view.k

    @property
    def r(self):
        return self.view.r

    @property
    def force(self):
        return self.view.force

    @property
    def torque(self):
        return self.view.torque

    @property
    def t(self):
        return self.view.t


def visible_weights(X: np.ndarray) -> np.ndarray:
    """Uniform weights (N,) on the topmost node of each (x, y) column of the nodes X (N, 3):
    the surface a depth camera looking down sees (meat.surface_offset for the mesh)."""
    key = np.round(X[:, :2], 9)
    cols, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    top = np.full(cols.shape[0], -1)
    for i in np.argsort(X[:, 2]):  # ascending: the last written per column is the topmost
        top[inv[i]] = i
    w = np.zeros(X.shape[0])
    w[top] = 1.0 / top.size
    return w


def box_mesh(dims: np.ndarray, centre: np.ndarray, n: int):
    from skfem import MeshHex

    axes = [np.linspace(c - d / 2, c + d / 2, n) for c, d in zip(centre, dims, strict=True)]
    return MeshHex.init_tensor(*axes)


def body_mesh(meat: MeatCut, nodes: int, element_size: float | None):
    """Hexahedral mesh of the cut: the voxels of a regular grid over its bounding box whose
    centres lie inside its shape (the whole grid for a box). With `element_size` (m) the grid
    spacing is fixed, so the element count grows with the cut's volume; else `nodes` per
    side of the bounding box."""
    from skfem import MeshHex

    ext = 2 * meat.shape.extent
    if element_size:
        counts = np.maximum(2, np.round(ext / element_size).astype(int) + 1)
    else:
        counts = np.full(3, nodes)
    axes = [
        np.linspace(c - e / 2, c + e / 2, n)
        for c, e, n in zip(meat.centre0, ext, counts, strict=True)
    ]
    full = MeshHex.init_tensor(*axes)
    if meat.shape.kind == "box":
        return full
    centres = full.p[:, full.t].mean(axis=1).T - meat.centre0
    t = full.t[:, meat.shape.inside(centres)]
    used, inv = np.unique(t, return_inverse=True)
    return MeshHex(
        np.ascontiguousarray(full.p[:, used]), np.ascontiguousarray(inv.reshape(t.shape))
    )


def footprint(
    mesh, X: np.ndarray, contact: np.ndarray, centre: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """The claw's patch: nodes of the boundary facets that face the claw (outward normal
    within 60 degrees of the horizontal claw direction) and lie within `radius` of the
    contact point, with their tributary areas (a quarter of each facet's area per node)."""
    d = (contact - centre) * [1.0, 1.0, 0.0]
    d /= np.linalg.norm(d)
    facets = mesh.boundary_facets()
    fn = mesh.facets[:, facets]  # (4, F)
    P = X[fn]  # (4, F, 3)
    normal = np.cross(P[1] - P[0], P[3] - P[0])
    area = np.linalg.norm(normal, axis=1)
    normal /= area[:, None]
    cell = mesh.f2t[0, facets]
    outward = P.mean(axis=0) - X[mesh.t[:, cell]].mean(axis=0)
    normal *= np.sign(np.einsum("fi,fi->f", normal, outward))[:, None]
    facing = normal @ d > 0.5
    node_area = np.zeros(X.shape[0])
    for k in range(4):
        np.add.at(node_area, fn[k, facing], area[facing] / 4)
    cand = np.flatnonzero(node_area > 0)
    dist = np.linalg.norm(X[cand] - contact, axis=1)
    inside = cand[dist <= radius]
    if inside.size == 0:  # a footprint smaller than the mesh spacing: the nearest node
        inside = cand[[int(np.argmin(dist))]]
    return inside, node_area[inside]


@dataclass(frozen=True)
class Fem:
    """One FEM body (the chunk of B bodies is FemBodies)."""

    Params: ClassVar[type] = FemParams

    meat: MeatCut
    tau: float
    body: FemBody
    hold_nodes: np.ndarray  # (N, 3) anchor offsets of every node from the grasp centre at grasp
    gravity: bool
    reduced: Optional[object] = None  # reduced.Reduced when mode == reduced

    @staticmethod
    def stiffness(mesh, meat: MeatCut) -> tuple[sp.csr_matrix, np.ndarray]:
        """K (3N, 3N) from Hooke's law and the dof numbering (3, N). The box mesh's cells are
        congruent, so scikit-fem assembles one cell's 24 x 24 matrix and it is scattered to
        every cell (COO; ~10x faster than assembling each cell at 31^3, and equal to
        scikit-fem's own assembly to rounding -- tested)."""
        import scipy.sparse as sp
        from skfem import Basis, ElementHex1, ElementVector, MeshHex, asm
        from skfem.models.elasticity import lame_parameters, linear_elasticity

        element = ElementVector(ElementHex1())
        basis = Basis(mesh, element, intorder=2)
        p = mesh.p[:, mesh.t[:, 0]]
        h = p.max(axis=1) - p.min(axis=1)
        one = Basis(MeshHex.init_tensor(*[np.array([0.0, d]) for d in h]), element, intorder=2)
        k1 = asm(linear_elasticity(*lame_parameters(meat.E, meat.nu)), one).toarray()
        ke = k1[np.ix_(one.element_dofs[:, 0], one.element_dofs[:, 0])]
        ed = basis.element_dofs  # (24, Ne)
        rows = np.repeat(ed, 24, axis=0)
        cols = np.tile(ed, (24, 1))
        vals = np.repeat(ke.ravel()[:, None], ed.shape[1], axis=1)
        n = basis.N
        K = sp.coo_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(n, n)).tocsr()
        return K, basis.nodal_dofs

    @classmethod
    def cached_stiffness(cls, mesh, meat: MeatCut, params) -> tuple[sp.csr_matrix, np.ndarray]:
        """K from the on-disk cache (cache.py: locked, checksummed) keyed by the backend, the
        mesh (node count, box size: K does not depend on where the box is) and the material."""
        if not params.cache_dir:
            return cls.stiffness(mesh, meat)
        from pathlib import Path

        from stbphd_cli.cache import cached

        key = {
            "what": "stiffness",
            "backend": params.name,
            "nodes": int(params.nodes),
            "element_size_cm": params.element_size_cm,
            "shape": shape_key(meat),
            "dims": [round(float(d), 12) for d in meat.dims],
            "E": meat.E,
            "nu": meat.nu,
        }

        def build():
            K, dofs = cls.stiffness(mesh, meat)
            return {
                "data": K.data,
                "indices": K.indices,
                "indptr": K.indptr,
                "shape": np.array(K.shape),
                "dofs": dofs,
            }

        a = cached(Path(params.cache_dir), key, build)
        import scipy.sparse as sp

        return sp.csr_matrix((a["data"], a["indices"], a["indptr"]), shape=tuple(a["shape"])), a[
            "dofs"
        ]

    @classmethod
    def reference(cls, body: FemBody, meat: MeatCut, params):
        """The factorisation of K + K_c (kept in memory for the job: it does not depend on the
        trial's density) and the reference modes (on disk, keyed like the stiffness plus the
        claws), computed once with the uniform-density mass."""
        key = (
            params.name,
            int(params.nodes),
            params.element_size_cm,
            shape_key(meat),
            tuple(np.round(meat.dims, 12)),
            meat.E,
            meat.nu,
            tuple(np.round(claws_of(meat, params) - meat.centre0, 9).ravel()),
            float(params.claw_radius_cm),
            float(params.claw_stiffness_n_m),
        )
        if key not in _FACTORS:
            _FACTORS.clear()  # one body at a time: a 31^3 factor is ~2 GiB
            _FACTORS[key] = factorize(body.KKc)
        solve = _FACTORS[key]
        key += (int(params.modes), params.basis)
        uniform = np.full(body.X.shape[0], meat.mass / body.X.shape[0])
        m_uniform = np.full_like(body.m_dof, meat.mass / body.X.shape[0])

        @big_solves()  # dozens of solves with the factor: the job's share of the cores
        def build():
            if params.basis == "eigen":
                return {"Phi": rd.reference_modes(body.KKc, solve, m_uniform, int(params.modes))}
            return {
                "Phi": rd.ritz_vectors(
                    solve, m_uniform, rd.load_vectors(body, uniform), 2 * int(params.modes)
                )
            }

        if params.cache_dir:
            from pathlib import Path

            from stbphd_cli.cache import cached

            basis = cached(
                Path(params.cache_dir), {"what": "modes", "key": list(map(str, key))}, build
            )["Phi"]
        else:
            basis = build()["Phi"]
        return solve, basis

    @classmethod
    def build(cls, params, meat: MeatCut, plan: GripperPlan, tau: float) -> "Fem":
        import scipy.sparse as sp

        h = from_cm(float(params.element_size_cm)) if params.element_size_cm else None
        mesh = body_mesh(meat, int(params.nodes), h)
        X = mesh.p.T.copy()
        K, dofs = cls.cached_stiffness(mesh, meat, params)
        # Lumped masses from element densities (zero-sum perturbation: total mass exact).
        cells = mesh.t.T  # (Ne, 8)
        centres = X[cells].mean(axis=1) - meat.centre0
        rel = meat.density.relative(centres)
        m_e = meat.mass / cells.shape[0] * (1.0 + rel)
        mass = np.zeros(X.shape[0])
        np.add.at(mass, cells.ravel(), np.repeat(m_e / 8, 8))
        geo_w = np.zeros(X.shape[0])  # the same lumping with a uniform density
        np.add.at(geo_w, cells.ravel(), 1.0 / (8 * cells.shape[0]))
        n_dof = K.shape[0]
        kc = np.zeros(n_dof)
        claw_nodes = []
        for c in claws_of(meat, params):
            nodes, area = footprint(mesh, X, c, meat.centre0, from_cm(float(params.claw_radius_cm)))
            w = float(params.claw_stiffness_n_m) * area / area.sum()
            for d in range(3):
                kc[dofs[d, nodes]] += w
            claw_nodes.append(nodes)
        Kc = sp.diags(kc).tocsr()
        Mv = np.zeros(n_dof)
        for d in range(3):
            Mv[dofs[d]] = mass
        # Stiffness-proportional damping at the claw-support frequency omega = sqrt(k_total / M).
        omega = np.sqrt(len(meat.claws) * float(params.claw_stiffness_n_m) / meat.mass)
        beta = 2 * float(params.damping_ratio) / omega
        C = (beta * K).tocsr()
        KKc = (K + Kc).tocsr()
        solve = factorize(sp.diags(Mv / tau) + C + tau * KKc) if params.mode == "full" else None
        half_height = float(X[:, 2].max() - X[:, 2].min()) / 2
        body = FemBody(
            X, mass, dofs, K, C, Kc, claw_nodes, solve, Mv, KKc, geo_w, visible_weights(X),
            half_height,
        )  # fmt: skip
        red = None
        if params.mode == "reduced":
            if not params.gravity:
                raise ValueError(
                    "dynamics.mode=reduced needs gravity (it is one of its load vectors)"
                )
            solve, basis = cls.reference(body, meat, params)
            red = rd.reduce(body, beta, int(params.modes), tau, basis, solve)
        return cls(meat, tau, body, X - plan.p[0], bool(params.gravity), red)

    def gravity_load(self) -> np.ndarray:
        b = self.body
        fg = np.zeros(b.X.shape[0] * 3)
        if self.gravity:
            for d in range(3):
                fg[b.dofs[d]] = b.mass * GRAVITY[d]
        return fg

    def init(self, plan: GripperPlan) -> FemState:
        """The grasp at rest relative to the gripper: the static sag (K + K_c) u0 = f_g
        (anchors at their grasp positions), moving with the gripper's initial velocity."""
        if self.reduced is not None:
            return self.reduced_view(
                0, 0.0, plan, rd.static_state(self.reduced, rd.coefficients(np.zeros(3)))
            )
        b = self.body
        u = factorize(b.KKc)(self.gravity_load())
        w = np.zeros_like(u)
        for d in range(3):
            w[b.dofs[d]] = plan.v[0][d]
        return self.full_state(0, 0.0, u, w, np.zeros(3), np.zeros(3))

    def full_state(self, k, t, u, v, force, torque, tilt=None) -> FemState:
        """The state of the full model with its point-mass view: CoG r = sum m_i x_i / M,
        its velocity, and the geometric centroid sum w_i x_i (w the volume shares)."""
        b = self.body
        pos = b.X + u[b.dofs].T
        V = v[b.dofs].T
        M = b.mass.sum()
        r = b.mass @ pos / M
        up = np.array([0.0, 0.0, b.half_height])  # lowered along the cut's own axis
        surface = b.vis_w @ pos - (up if tilt is None else tilt_matrix(tilt) @ up)
        return FemState(u, v, View(k, t, r, b.mass @ V / M, force, torque), b.geo_w @ pos, surface)

    def cog_seconds(self, steps: int) -> float:
        """Seconds the per-element CoG computation r_c = sum_i m_i x_i / M takes over
        `steps` steps on this body (what the paper's ~2 s computation time includes),
        measured: one evaluation per step from the nodal masses and positions."""
        import time

        b = self.body
        M = b.mass.sum()
        u = np.zeros(b.X.shape[0] * 3)
        t0 = time.thread_time()  # CPU time, as the filters' times (jit.on_threads)
        for _ in range(steps):
            _ = b.mass @ (b.X + u[b.dofs].T) / M
        return time.thread_time() - t0

    def anchors(self, plan: GripperPlan, k: int, tilt) -> np.ndarray:
        """Displacement a (3N,) of the claw anchor points: rigid with the gripper."""
        R = np.eye(3) if tilt is None else tilt_matrix(tilt)
        target = plan.p[k] + self.hold_nodes @ R.T
        a = np.zeros(self.body.X.shape[0] * 3)
        disp = target - self.body.X
        for d in range(3):
            a[self.body.dofs[d]] = disp[:, d]
        return a

    def reduced_view(self, k: int, t: float, plan: GripperPlan, rs) -> FemState:
        disp = plan.p[k] - plan.p[0]
        cog, vel_rel, force, torque = rd.outputs(self.reduced, rs, disp, plan.p[k])
        view = View(k, t, cog, plan.v[k] + vel_rel, force, torque)
        cen, sur = rd.centroid(self.reduced, rs, disp)
        return FemState(rs, None, view, cen, sur)

    def step(self, s: FemState, plan: GripperPlan, tilt: np.ndarray | None = None) -> FemState:
        if self.reduced is not None:
            if tilt is not None and np.any(tilt != 0):
                raise ValueError(
                    "dynamics.mode=reduced models a translating gripper; with posture "
                    "correction use dynamics.mode=full"
                )
            rs = rd.advance(self.reduced, s.u, rd.coefficients(plan.a[s.k]))
            return self.reduced_view(s.k + 1, s.t + self.tau, plan, rs)
        b, tau = self.body, self.tau
        a = self.anchors(plan, s.k + 1, tilt)
        rhs = b.m_dof * s.w / tau - b.KKc @ s.u + b.Kc @ a + self.gravity_load()
        v = b.solve(rhs)
        u = s.u + tau * v
        f_claw = b.Kc @ (a - u)  # what the claw springs apply to the body
        F = np.array([f_claw[b.dofs[d]].sum() for d in range(3)])
        pos = b.X + u[b.dofs].T
        torque = np.cross(pos - plan.p[s.k + 1], f_claw[b.dofs].T).sum(axis=0)  # at the step's end
        return self.full_state(s.k + 1, s.t + tau, u, v, F, torque, tilt)


@dataclass
class LatticeParams(FemParams):
    name: str = "lattice"


@dataclass(frozen=True)
class Lattice(Fem):
    """The paper's lumped-mass model (Section 3.1): f_i^int = sum_{j in N(i)} k_ij (b_j - b_i),
    here as linear central springs along each bond, f_i = k (e e^T)(u_j - u_i), between the
    nodes of the same box grid: the 6 nearest and 12 face-diagonal neighbours (18 in all).
    With equal spring constants this lattice is isotropic with Lame constants
    lambda = mu = k / h (h the spacing), i.e. nu = 0.25 whatever meat.nu says (the Cauchy
    relation of central-force lattices), and E = 5 k / (2 h), so k = 2 E h / 5. A
    6-neighbour lattice would have no shear stiffness. Mass, damping, claws and time
    stepping are those of the FEM backend."""

    Params: ClassVar[type] = LatticeParams

    @staticmethod
    def stiffness(mesh, meat: MeatCut) -> tuple[sp.csr_matrix, np.ndarray]:
        """Assembled cell by cell so that surface bonds get their share: each of a cell's 12
        edges carries k / 4 (an interior edge is shared by 4 cells) and each of its 12 face
        diagonals k / 2 (shared by 2); body diagonals carry nothing."""
        import scipy.sparse as sp

        X = mesh.p.T
        n = X.shape[0]
        cells = mesh.t.T  # (Ne, 8)
        h = float(np.min(np.linalg.norm(X[cells[0, 1:]] - X[cells[0, 0]], axis=1)))
        k = 2.0 * meat.E * h / 5.0
        pairs = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)])
        i, j = cells[:, pairs[:, 0]].ravel(), cells[:, pairs[:, 1]].ravel()
        d = X[j] - X[i]
        length2 = np.einsum("bi,bi->b", d, d) / h**2
        share = np.where(
            np.isclose(length2, 1.0), 0.25, np.where(np.isclose(length2, 2.0), 0.5, 0.0)
        )
        keep = share > 0
        i, j, d, share = i[keep], j[keep], d[keep], share[keep]
        blk = (
            (k * share / np.einsum("bi,bi->b", d, d))[:, None, None] * d[:, :, None] * d[:, None, :]
        )
        rows, cols, vals = [], [], []
        r3, c3 = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        for a, b, sign in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
            rows.append((3 * a[:, None, None] + r3).ravel())
            cols.append((3 * b[:, None, None] + c3).ravel())
            vals.append((sign * blk).ravel())
        K = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(3 * n, 3 * n),
        )
        dofs = 3 * np.arange(n)[None, :] + np.arange(3)[:, None]
        return K, dofs


def _tilts_in_full_mode(params) -> bool:
    return params.mode == "full"


@DYNAMICS.register("fem")
@dataclass(frozen=True)
class FemBodies(PerTrial):
    """B FEM bodies, each stepped on its own (a sparse solve or a modal step a fine step)."""

    Params: ClassVar[type] = FemParams
    CHECKS: ClassVar[tuple] = ()
    BODY: ClassVar[type] = Fem
    follows_tilt: ClassVar = staticmethod(_tilts_in_full_mode)


@DYNAMICS.register("lattice")
@dataclass(frozen=True)
class LatticeBodies(PerTrial):
    Params: ClassVar[type] = LatticeParams
    CHECKS: ClassVar[tuple] = ()
    BODY: ClassVar[type] = Lattice
    follows_tilt: ClassVar = staticmethod(_tilts_in_full_mode)
