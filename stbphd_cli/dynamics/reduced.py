"""Reduced-order model of the FEM / lattice body for fast sweeps (DESIGN.md: rigid motion +
static correction + fixed-claw modes, each mode integrated exactly).

With u = u_r + w, u_r the rigid translation of the gripper (every node moves with it) and
M u'' + C u' + (K + K_c) u = K_c a + f_g, the anchors moving rigidly (a = u_r on the claws)
and K u_r = 0 give
    M w'' + C w' + (K + K_c) w = f_g - M u_r'' = G c(t),   G = [f_g, M e_x, M e_y, M e_z],
    c = [1, -a_x, -a_y, -a_z]   (a the gripper's acceleration, held over a step).
w = Phi q + S c: Phi the m lowest mass-normalised modes of (K + K_c) phi = omega^2 M phi
in a reference basis computed once per mesh/material/claws and cached (`basis: ritz`, the
default: load-dependent Ritz vectors, Wilson, Yuan & Dickens 1982, a block Krylov space
K^-1 (M K^-1)^j G -- a few block solves; `basis: eigen`: the exact lowest eigenvectors by
shift-invert Lanczos, ~60 single solves); a trial's own density field
enters by a Rayleigh-Ritz update in that basis plus the static responses K^-1 G; each
q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = phi_i^T G c integrated
exactly for a step-wise constant c (matrix exponential), zeta_i = beta omega_i / 2 (the
stiffness-proportional damping projected on the modes, with K + K_c for K); the static
correction S = ((K + K_c)^-1 - Phi Omega^-2 Phi^T) G restores the truncated modes' static
response exactly. CoG, claw force and torque are linear in (q, c): a step costs O(m).
Translation only: a tilting gripper needs the full solve (mode: full).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # scipy is imported where it is used: a point-mass run never loads it
    import scipy.sparse as sp

from stbphd_cli.units import GRAVITY


@dataclass(frozen=True)
class Reduced:
    omega: np.ndarray  # (m,)
    Ad: np.ndarray  # (m, 2, 2) exact one-step transition of [q, q']
    Bd: np.ndarray  # (m, 2) response to a unit constant modal force over a step
    PhiG: np.ndarray  # (m, 4) modal forcing per unit c
    cog_q: np.ndarray  # (3, m) CoG shift per unit q
    cog_s: np.ndarray  # (3, 4) CoG shift of the static correction per unit c
    force_q: np.ndarray  # (3, m) claw force per unit q
    force_s: np.ndarray  # (3, 4)
    claw_dofs: np.ndarray  # (3, n_claw_nodes) dofs of the claw nodes
    claw_X: np.ndarray  # (n_claw_nodes, 3)
    kc_claw: np.ndarray  # (3, n_claw_nodes) claw spring stiffness per dof
    Phi_claw: np.ndarray  # (3, n_claw_nodes, m)
    S_claw: np.ndarray  # (3, n_claw_nodes, 4)
    cog0: np.ndarray  # (3,) undeformed CoG at grasp
    cen_q: np.ndarray  # (3, m) geometric-centroid shift per unit q
    cen_s: np.ndarray  # (3, 4)
    cen0: np.ndarray  # (3,) undeformed geometric centroid at grasp
    sur_q: np.ndarray  # (3, m) the visible surface's centroid shift per unit q
    sur_s: np.ndarray  # (3, 4)
    sur0: np.ndarray  # (3,) the camera's centre estimate at grasp (lowered by half the height)


def load_vectors(body, mass: np.ndarray | None = None) -> np.ndarray:
    """G = [f_g, M e_x, M e_y, M e_z] (3N, 4) for the body's nodal masses (N,) or `mass`."""
    mass = body.mass if mass is None else mass
    G = np.zeros((body.KKc.shape[0], 4))
    for d in range(3):
        G[body.dofs[d], 0] = mass * GRAVITY[d]
        G[body.dofs[d], 1 + d] = mass
    return G


def reference_modes(KK: sp.spmatrix, solve, m_dof: np.ndarray, n_modes: int) -> np.ndarray:
    """The n lowest modes of (K + K_c) phi = omega^2 M phi by shift-invert Lanczos, the
    inverse applied with the given factorisation of K + K_c."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import LinearOperator, eigsh

    n = KK.shape[0]
    OPinv = LinearOperator((n, n), matvec=lambda x: solve(np.asarray(x).ravel()), dtype=float)
    # tol 1e-8: the modes feed a Ritz update, machine precision buys nothing but restarts.
    _, Phi = eigsh(
        KK,
        k=min(n_modes, n - 2),
        M=sp.diags(m_dof).tocsc(),
        sigma=0.0,
        which="LM",
        OPinv=OPinv,
        tol=1e-8,
    )
    return Phi


def ritz_vectors(solve, m_dof: np.ndarray, G: np.ndarray, n_vectors: int) -> np.ndarray:
    """Load-dependent Ritz vectors (Wilson, Yuan & Dickens 1982, Earthq. Eng. Struct. Dyn.
    10:813): X_1 = (K + K_c)^-1 G, X_(j+1) = (K + K_c)^-1 M X_j, each block M-orthogonalised
    against all before (twice: classical Gram-Schmidt loses orthogonality in one pass) and
    M-orthonormalised within itself, dropping directions that are numerically dependent.
    The space holds exactly the response to the loads G c(t) at low frequency, which is all
    the reduced model is driven by; it costs ceil(n / 4) block solves where Lanczos needs
    ~6 n single solves. Returns (3N, <= n_vectors)."""
    from scipy.linalg import eigh

    V = np.empty((G.shape[0], 0))
    X = solve(G)
    while V.shape[1] < n_vectors:
        for _ in range(2):
            X = X - V @ (V.T @ (m_dof[:, None] * X))
        w, U = eigh(X.T @ (m_dof[:, None] * X))
        keep = w > 1e-10 * w.max()
        if not keep.any():
            break
        V = np.hstack([V, X @ (U[:, keep] / np.sqrt(w[keep]))])
        X = solve(m_dof[:, None] * V[:, -int(keep.sum()) :])
    return V[:, :n_vectors]


def ritz(
    KK: sp.spmatrix, m_dof: np.ndarray, V: np.ndarray, n_modes: int
) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh-Ritz in span(V): the n lowest (omega^2, M-normalised modes) of the projected
    problem (V^T (K + K_c) V) y = omega^2 (V^T M V) y. Exact when V holds the true modes; a
    new density field (new M) costs one small dense eigenproblem instead of a new Lanczos."""
    from scipy.linalg import eigh

    Q, _ = np.linalg.qr(V)
    Kr = Q.T @ (KK @ Q)
    Mr = Q.T @ (m_dof[:, None] * Q)
    w2, Y = eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    return w2[:n_modes], Q @ Y[:, :n_modes]


def reduce(body, beta: float, n_modes: int, tau: float, basis: np.ndarray, solve) -> Reduced:
    """The reduced model of `body` for its own mass matrix, from a reference basis (modes of
    a reference body of the same mesh, material and claws) enriched with the static
    responses to this body's loads, via Rayleigh-Ritz. `solve` applies (K + K_c)^-1."""
    from scipy.linalg import expm

    KK = body.KKc
    G = load_vectors(body)
    KG = solve(G)
    w2, Phi = ritz(KK, body.m_dof, np.hstack([basis, KG]), n_modes)
    omega = np.sqrt(np.maximum(w2, 0.0))
    PhiG = Phi.T @ G
    S = KG - Phi @ (PhiG / w2[:, None])
    Ad, Bd = np.empty((n_modes, 2, 2)), np.empty((n_modes, 2))
    for i, (w, z) in enumerate(zip(omega, beta * omega / 2, strict=True)):
        A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
        E = expm(A * tau)
        Ad[i] = E
        Bd[i] = np.linalg.solve(A, (E - np.eye(2)) @ np.array([0.0, 1.0]))
    Mt = body.mass.sum()
    cog_q = np.stack([body.mass @ Phi[body.dofs[d]] for d in range(3)]) / Mt
    cog_s = np.stack([body.mass @ S[body.dofs[d]] for d in range(3)]) / Mt
    kc = body.Kc.diagonal()
    claw_nodes = np.unique(np.concatenate(body.claw_nodes))
    cd = body.dofs[:, claw_nodes]
    force_q = np.stack([-(kc[cd[d]] @ Phi[cd[d]]) for d in range(3)])
    force_s = np.stack([-(kc[cd[d]] @ S[cd[d]]) for d in range(3)])
    w = body.geo_w
    cen_q = np.stack([w @ Phi[body.dofs[d]] for d in range(3)])
    cen_s = np.stack([w @ S[body.dofs[d]] for d in range(3)])
    vw = body.vis_w
    sur_q = np.stack([vw @ Phi[body.dofs[d]] for d in range(3)])
    sur_s = np.stack([vw @ S[body.dofs[d]] for d in range(3)])
    return Reduced(
        omega,
        Ad,
        Bd,
        PhiG,
        cog_q,
        cog_s,
        force_q,
        force_s,
        cd,
        body.X[claw_nodes],
        kc[cd],
        Phi[cd],
        S[cd],
        body.mass @ body.X / Mt,
        cen_q,
        cen_s,
        w @ body.X,
        sur_q,
        sur_s,
        vw @ body.X - np.array([0.0, 0.0, body.half_height]),
    )


@dataclass(frozen=True)
class ReducedState:
    """Modal coordinates x = [q, q'] (m, 2), the forcing coefficients c (4,) last applied."""

    x: np.ndarray
    c: np.ndarray


def coefficients(accel: np.ndarray) -> np.ndarray:
    return np.array([1.0, -accel[0], -accel[1], -accel[2]])


def static_state(red: Reduced, c: np.ndarray) -> ReducedState:
    """At rest relative to the gripper: q = Omega^-2 Phi^T G c (with S c this is the exact
    static deformation)."""
    q = red.PhiG @ c / red.omega**2
    return ReducedState(np.stack([q, np.zeros_like(q)], axis=1), c)


def advance(red: Reduced, s: ReducedState, c: np.ndarray) -> ReducedState:
    f = red.PhiG @ c
    x = np.einsum("mij,mj->mi", red.Ad, s.x) + red.Bd * f[:, None]
    return ReducedState(x, c)


def outputs(red: Reduced, s: ReducedState, disp: np.ndarray, grip: np.ndarray):
    """CoG (3,), CoG velocity relative to the gripper (3,), claw force (3,) and torque about
    the grasp centre (3,) for gripper translation `disp` (3,) since grasp."""
    q, qd = s.x[:, 0], s.x[:, 1]
    cog = red.cog0 + disp + red.cog_q @ q + red.cog_s @ s.c
    vel_rel = red.cog_q @ qd
    force = red.force_q @ q + red.force_s @ s.c
    w = red.Phi_claw @ q + red.S_claw @ s.c  # (3, n_claw)
    f_nodes = -(red.kc_claw * w).T  # (n_claw, 3)
    pos = red.claw_X + disp + w.T
    torque = np.cross(pos - grip, f_nodes).sum(axis=0)
    return cog, vel_rel, force, torque


def centroid(red: Reduced, s: ReducedState, disp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The geometric centroid and the camera's surface estimate (3,) each for gripper
    translation `disp` (3,): linear in (q, c) as the CoG is, with volume weights (or the
    visible nodes' weights) instead of masses."""
    q = s.x[:, 0]
    return (
        red.cen0 + disp + red.cen_q @ q + red.cen_s @ s.c,
        red.sur0 + disp + red.sur_q @ q + red.sur_s @ s.c,
    )
