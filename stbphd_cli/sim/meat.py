"""The meat cut: mass/volume, box geometry, zero-sum density perturbation and claw placement
(paper Section 3.1 and Table 1). Lengths in metres.

A chunk's cuts are drawn at once (build_cuts): every random number from draws.py, streams
"meat.*", so a cut depends only on (seed, trial). Its density is lean muscle with, for
`composition: layered`, a fat cap and a bone of their own densities (what makes a real cut's
CoG lie centimetres from its geometric centre), times a smooth random field (marbling),
normalised so that the mass is exactly M on every discretisation (paper Section 3.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np
from numba import njit

from stbphd_cli import draws
from stbphd_cli.fields import param
from stbphd_cli.jit import on_threads, pairwise_sum
from stbphd_cli.units import from_cm


@dataclass
class MeatParams:
    """A meat cut (paper Table 1). Give `mass` or `volume`; the other is rho0 times/over it.

    If `mass` is set it wins and the volume is mass / rho0 (so `mass=5.74` on any preset
    resizes the cut); otherwise mass = rho0 * volume.
    """

    name: str = "sim_cut"
    # Plausibility ranges (a cut a robot gripper lifts), beyond which a value is a typo.
    mass: Optional[float] = param(None, ge=0.01, le=1000, nullable=True, unit="kg")
    volume: Optional[float] = param(None, ge=1e-6, le=1.0, nullable=True, unit="m^3")
    rho0: float = param(975.0, ge=100, le=3000, unit="kg/m^3", doc="mean density")
    aspect: List[float] = param(
        [1.0, 1.0, 1.0],
        ge=0.01,
        le=100,
        length=3,
        allowed="3 ratios in [0.01, 100]",
        doc="box side ratios x:y:z",
    )
    shape: str = param(
        "box",
        choices=("box", "blob"),
        doc="box, or blob: a seeded smooth irregular cut of the same volume",
    )
    blob_roughness: float = param(0.15, ge=0, lt=0.5, doc="relative radius modulation of the blob")
    blob_modes: int = param(4, ge=1, le=64)
    density_amplitude: float = param(
        0.04, ge=0, lt=1, doc="std of the smooth part of delta_rho / rho0 (marbling)"
    )
    density_modes: int = param(6, ge=1, le=256, doc="smooth random Fourier modes in delta_rho")
    composition: str = param(
        "smooth",
        choices=("smooth", "layered"),
        doc="smooth: the random smooth field alone; layered: lean with a fat cap and a bone "
        "(their densities below), the smooth field on top",
    )
    fat_cap_frac: List[float] = param(
        [0.15, 0.35],
        ge=0,
        lt=1,
        length=2,
        rule=lambda v: v[0] <= v[1],
        allowed="[lo, hi] with 0 <= lo <= hi < 1",
        doc="the fat cap's share of the height, drawn per cut in [lo, hi]",
    )
    lean_density: float = param(1060.0, ge=800, le=1300, unit="kg/m^3", doc="muscle")
    fat_density: float = param(920.0, ge=800, le=1100, unit="kg/m^3", doc="adipose tissue")
    bone_density: float = param(1900.0, ge=1000, le=2500, unit="kg/m^3", doc="cortical bone")
    bone_radius_frac: float = param(
        0.08, ge=0, lt=0.5, doc="the bone's radius over the smallest side (0: no bone)"
    )
    E: float = param(3.0e6, ge=1e2, le=1e10, unit="Pa", doc="Young's modulus (soft tissue)")
    nu: float = param(0.45, gt=0, lt=0.5, doc="Poisson's ratio")
    claws: int = param(6, ge=1, le=64)
    claw_angles_deg: Optional[List[float]] = param(
        None,
        nullable=True,
        ge=-360,
        le=360,
        unit="deg",
        doc="around the vertical axis; null = even",
    )
    claw_jitter_deg: float = param(
        12.0, ge=0, le=90, unit="deg", doc="seeded asymmetry per claw angle"
    )
    claw_height_frac: float = param(0.6, gt=0, lt=1, doc="claw contact height / box height")
    initial_cog_cm: List[float] = param(
        [24.97, 20.01, 7.49],
        length=3,
        ge=-1000,
        le=1000,
        allowed="3 coordinates in [-1000, 1000] cm (a cell's workspace)",
        unit="cm",
    )
    initial_speed_cm_s: float = param(2.0, ge=0, le=1000, unit="cm/s", doc="initial lift speed")


@dataclass(frozen=True)
class Shape:
    """The cut's shape, body-local (centred at its geometric centre): a box of half extents
    `half`, or a seeded smooth blob -- an ellipsoid of semi-axes `half` whose radius is
    modulated by 1 + eps * sum_j cos(k_j . n + phi_j) / sqrt(J) in each direction n."""

    kind: str
    half: np.ndarray
    k: np.ndarray
    phi: np.ndarray
    eps: float

    def inside(self, x: np.ndarray) -> np.ndarray:
        """Which points (N, 3) lie inside."""
        if self.kind == "box":
            return np.all(np.abs(x) <= self.half + 1e-12, axis=1)
        y = x / self.half
        r = np.linalg.norm(y, axis=1)
        n = y / np.maximum(r, 1e-12)[:, None]
        lim = 1.0 + self.eps * np.cos(n @ self.k.T + self.phi).sum(axis=1) / np.sqrt(len(self.phi))
        return r <= lim

    @property
    def extent(self) -> np.ndarray:
        """Half extents of a bounding box."""
        return self.half * (1.0 + (self.eps if self.kind == "blob" else 0.0))


def make_shape(spec: MeatParams, dims: np.ndarray, seed: int = 0, trial: int = 0) -> Shape:
    """The cut's shape: the box of side lengths dims, or a blob of its volume drawn from the
    stream "meat.shape" of (seed, trial)."""
    if spec.shape == "box":
        return Shape("box", dims / 2, np.zeros((0, 3)), np.zeros(0), 0.0)
    # An ellipsoid of the box's volume: semi-axes (6 / pi)^(1/3) times the half sides.
    half = dims / 2 * (6.0 / np.pi) ** (1.0 / 3.0)
    J = int(spec.blob_modes)
    u = draws.uniform(seed, [trial], "meat.shape", 4 * J)[0]
    k = 2.0 * np.sqrt(2.0) * _erfinv(2.0 * u[: 3 * J] - 1.0).reshape(J, 3)  # N(0, 2^2)
    blob = Shape("blob", half, k, 2 * np.pi * u[3 * J :], float(spec.blob_roughness))
    # The modulation changes the volume: rescale so the blob has the spec's volume (counted
    # on a 48^3 grid over its bounding box).
    pts = cell_centres(2 * blob.extent, 48)
    vol = blob.inside(pts).mean() * float(np.prod(2 * blob.extent))
    scale = (float(np.prod(dims)) / vol) ** (1.0 / 3.0)
    return Shape("blob", half * scale, blob.k, blob.phi, blob.eps)


def _erfinv(x: np.ndarray) -> np.ndarray:
    from scipy.special import erfinv

    return erfinv(x)


@dataclass(frozen=True)
class MeatCut:
    """mass M (kg), volume V (m^3), box side lengths `dims` (3,), the CoG at grasp `cog0`
    (3,), its offset from the box's geometric centre caused by delta_rho `density_offset`
    (3,), the claw contact points `claws` (n, 3), all in the world frame; the density field
    (any backend evaluates it on its own discretisation) and the material E (Pa), nu."""

    mass: float
    volume: float
    dims: np.ndarray
    cog0: np.ndarray
    density_offset: np.ndarray
    claws: np.ndarray
    density: DensityField
    E: float
    nu: float
    shape: Shape
    nominal_claws: np.ndarray | None = None  # (n, 3) at the nominal angles (no jitter)
    surface_offset0: np.ndarray | None = None  # (3,) surface_offset of the upright cut

    @property
    def centre0(self) -> np.ndarray:
        """Geometric centre of the box at grasp."""
        return self.cog0 - self.density_offset

    @property
    def grip_centre0(self) -> np.ndarray:
        """Mean claw contact point at grasp: where the gripper holds the cut."""
        return self.claws.mean(axis=0)


def mass_and_volume(spec: MeatParams) -> tuple[float, float]:
    """M and V from the spec: a given mass wins (V = M / rho0), else M = rho0 V."""
    if spec.mass is not None:
        return float(spec.mass), float(spec.mass) / float(spec.rho0)
    if spec.volume is None:
        raise ValueError("meat: give mass or volume")
    return float(spec.rho0) * float(spec.volume), float(spec.volume)


def box_dims(volume: float, aspect) -> np.ndarray:
    """Side lengths a * s with prod = V, for aspect ratios a (3,)."""
    a = np.asarray(aspect, dtype=float)
    return a * (volume / np.prod(a)) ** (1.0 / 3.0)


@dataclass(frozen=True)
class DensityField:
    """delta_rho / rho0 of a cut, body-local: the composition c(x) -- 1 in lean muscle,
    fat / lean above z = fat_z (the fat cap), bone / lean within bone[2] of the bone's axis
    (parallel to x through y = bone[0], z = bone[1]) -- times 1 + s(x), s the smooth random
    field (plane waves cos(k_j . x + phi_j) summed, centred and scaled to std `amplitude`
    over the discretisation's points), normalised to mean 1 over them:
        delta = c (1 + s) / mean(c (1 + s)) - 1,
    so the lumped masses M (1 + delta_i) / N sum to M exactly (paper Section 3.1)."""

    k: np.ndarray
    phi: np.ndarray
    amplitude: float
    fat_z: float = np.inf
    bone: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ratios: np.ndarray = field(default_factory=lambda: np.ones(2))  # fat / lean, bone / lean

    def phases(self, points: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """k_j . x + phi_j at the points (N, 3): (N, modes) (into `out` if given)."""
        out = np.matmul(points, self.k.T, out=out)
        out += self.phi
        return out

    def composition(self, points: np.ndarray) -> np.ndarray:
        """c(x) at the points (N, 3)."""
        c = np.ones(points.shape[0])
        c[points[:, 2] > self.fat_z] = self.ratios[0]
        d2 = (points[:, 1] - self.bone[0]) ** 2 + (points[:, 2] - self.bone[1]) ** 2
        c[d2 < self.bone[2] ** 2] = self.ratios[1]
        return c

    def relative(self, points: np.ndarray) -> np.ndarray:
        """delta at the lumped-mass points (N, 3) of a discretisation (equal volumes)."""
        s = relative_batch(self.phases(points)[None], np.array([self.amplitude]))[0]
        rho = self.composition(points) * (1.0 + s)
        return rho / rho.mean() - 1.0


def relative_batch(phases: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """The smooth field s of B fields from their phases (B, N, modes) and amplitudes (B,):
    f = sum_j cos(phase_j), f -= mean f, f * amplitude / std f (unchanged if std is 0) ->
    (B, N). Compiled and run on threads; numpy's own arithmetic (cos, and its order of
    summation; tested)."""
    out = np.empty(phases.shape[:2])
    on_threads(_relative, phases.shape[0], np.ascontiguousarray(phases), amplitude, out)
    return out


@njit(cache=True, nogil=True)
def _relative(b0, b1, phases, amplitude, out):
    N, J = phases.shape[1], phases.shape[2]
    row = np.empty(J)
    d = np.empty(N)
    for b in range(b0, b1):
        f = out[b]
        for i in range(N):
            for j in range(J):
                row[j] = np.cos(phases[b, i, j])
            f[i] = pairwise_sum(row, 0, J)
        mean = pairwise_sum(f, 0, N) / N
        for i in range(N):
            f[i] = f[i] - mean
        mean = pairwise_sum(f, 0, N) / N  # np.std's own mean
        for i in range(N):
            d[i] = f[i] - mean
            d[i] = d[i] * d[i]
        std = np.sqrt(pairwise_sum(d, 0, N) / N)
        if std > 0:
            scale = amplitude[b] / std
            for i in range(N):
                f[i] = f[i] * scale


@njit(cache=True, nogil=True)
def _offsets(b0, b1, axes, idx, pts, k, phi, amp, fat_z, bone, ratios, out):
    """The CoG offset sum_i rho_i x_i / sum_i rho_i (DensityField.relative's rho) of trials
    b0 .. b1 - 1 at the grid points x_i = pts[i] = (axes[0][idx_i0], axes[1][idx_i1],
    axes[2][idx_i2]). The points lie on a tensor grid, so each plane wave is cos(k_x x +
    k_y y + k_z z + phi) = Re(P[a, b] Q[c]) with P = e^{i k_x x_a} e^{i k_y y_b} (a table
    per mode) and Q = e^{i (k_z z_c + phi)}: two products a point instead of a cosine. A
    point's modes are summed in their order, one point after the other (its grid indices
    read once, not once a mode)."""
    N, J, n = idx.shape[0], k.shape[1], axes.shape[1]
    Pr, Pi = np.empty((J, n, n)), np.empty((J, n, n))
    Qr, Qi = np.empty((J, n)), np.empty((J, n))
    Cb, Sb = np.empty(n), np.empty(n)
    f = np.empty(N)
    for b in range(b0, b1):
        for j in range(J):
            for q in range(n):
                Qr[j, q] = np.cos(k[b, j, 2] * axes[2, q] + phi[b, j])
                Qi[j, q] = np.sin(k[b, j, 2] * axes[2, q] + phi[b, j])
                Cb[q], Sb[q] = np.cos(k[b, j, 1] * axes[1, q]), np.sin(k[b, j, 1] * axes[1, q])
            for qa in range(n):
                ca, sa = np.cos(k[b, j, 0] * axes[0, qa]), np.sin(k[b, j, 0] * axes[0, qa])
                for qb in range(n):
                    cb, sb = Cb[qb], Sb[qb]
                    Pr[j, qa, qb] = ca * cb - sa * sb
                    Pi[j, qa, qb] = ca * sb + sa * cb
        for i in range(N):
            ia, ib, ic = idx[i, 0], idx[i, 1], idx[i, 2]
            acc = 0.0
            for j in range(J):
                acc += Pr[j, ia, ib] * Qr[j, ic] - Pi[j, ia, ib] * Qi[j, ic]
            f[i] = acc
        mean = 0.0
        for i in range(N):
            mean += f[i]
        mean /= N
        var = 0.0
        for i in range(N):
            f[i] -= mean
            var += f[i] * f[i]
        std = np.sqrt(var / N)
        scale = amp[b] / std if std > 0 else 0.0
        tot, cx, cy, cz = 0.0, 0.0, 0.0, 0.0
        for i in range(N):
            x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
            c = 1.0
            if z > fat_z[b]:
                c = ratios[0]
            if (y - bone[b, 0]) ** 2 + (z - bone[b, 1]) ** 2 < bone[b, 2] ** 2:
                c = ratios[1]
            rho = c * (1.0 + f[i] * scale)
            tot += rho
            cx += rho * x
            cy += rho * y
            cz += rho * z
        out[b, 0], out[b, 1], out[b, 2] = cx / tot, cy / tot, cz / tot


def cell_centres(dims: np.ndarray, n: int) -> np.ndarray:
    """Centres of an n^3 grid of equal cells filling the box centred at 0: (n^3, 3)."""
    axes = [(np.arange(n) + 0.5) / n * d - d / 2 for d in dims]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def claw_points(shape: Shape, angles_deg: np.ndarray, height_frac: float) -> np.ndarray:
    """Contact points (n, 3), body-local: where a horizontal ray at each angle around the
    vertical axis, at height (height_frac - 1/2) * 2 * half_z above the centre, leaves the
    shape (a box exactly; a blob by bisection on Shape.inside)."""
    if shape.kind == "box":
        return box_claw_points(shape.half[None], np.asarray(angles_deg)[None], height_frac)[0]
    th = np.deg2rad(angles_deg)
    d = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=1)
    z = (height_frac - 0.5) * 2 * shape.half[2]
    lo, hi = np.zeros(len(th)), np.full(len(th), 2.0 * float(shape.extent.max()))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = shape.inside(d * mid[:, None] + [0.0, 0.0, z])
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return d * lo[:, None] + [0.0, 0.0, z]


def box_claw_points(half: np.ndarray, angles_deg: np.ndarray, height_frac: float) -> np.ndarray:
    """claw_points of B boxes at once: half extents (B, 3), angles (B, n) -> (B, n, 3); the
    ray d = (cos, sin, 0) leaves the box at t = min(h_x / |d_x|, h_y / |d_y|)."""
    th = np.deg2rad(angles_deg)
    d = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=2)
    with np.errstate(divide="ignore"):
        t = np.minimum(half[:, None, 0] / np.abs(d[..., 0]), half[:, None, 1] / np.abs(d[..., 1]))
    out = d * t[..., None]
    out[..., 2] = ((height_frac - 0.5) * 2 * half[:, 2])[:, None]
    return out


@dataclass(frozen=True)
class CutGeometry:
    """What a cut's trials share unless the shape is drawn: box side lengths dims (3,), the
    shape, and its lumped-mass points inside (N, 3), body-local, with their indices (N, 3)
    on the grid whose axes (3, n) they lie on."""

    dims: np.ndarray
    shape: Shape
    points: np.ndarray
    axes: np.ndarray
    index: np.ndarray


def cut_geometry(spec: MeatParams, seed: int = 0, trial: int = 0, grid: int = 11) -> CutGeometry:
    """The cut's geometry (a blob's shape draws from (seed, trial); a box draws nothing)."""
    mass, volume = mass_and_volume(spec)
    dims = box_dims(volume, spec.aspect)
    shape = make_shape(spec, dims, seed, trial)
    ext = 2 * shape.extent
    axes = np.stack([(np.arange(grid) + 0.5) / grid * d - d / 2 for d in ext])
    index = np.stack(np.meshgrid(*[np.arange(grid)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = axes[np.arange(3), index]
    keep = shape.inside(pts)
    return CutGeometry(dims, shape, pts[keep], axes, index[keep])


def claw_angles(spec: MeatParams) -> np.ndarray:
    """The claws' nominal angles (deg): the given ones, or evenly spaced."""
    n = int(spec.claws)
    if spec.claw_angles_deg is not None:
        angles = np.asarray(spec.claw_angles_deg, dtype=float)
        if angles.shape != (n,):
            raise ValueError(f"meat.claw_angles_deg has {angles.size} angles for {n} claws")
        return angles
    return np.arange(n) * 360.0 / n


def draw_fields(spec: MeatParams, geo: CutGeometry, seed: int, trials) -> list[DensityField]:
    """The density fields of the trials: plane waves k ~ U(-1, 1) 2 pi / side, phi ~ U(0,
    2 pi) (stream "meat.density"); for a layered cut a fat cap of a share U(fat_cap_frac) of
    the height and a bone of radius bone_radius_frac x the smallest side, its axis uniform
    over the lower part of the section that keeps it inside (stream "meat.composition")."""
    J, B = int(spec.density_modes), len(trials)
    u = draws.uniform(seed, trials, "meat.density", 4 * J)
    k = (2.0 * u[:, : 3 * J] - 1.0).reshape(B, J, 3) * (2.0 * np.pi / geo.dims)
    phi = 2.0 * np.pi * u[:, 3 * J :]
    amp = float(spec.density_amplitude)
    if spec.composition != "layered":
        return [DensityField(k[b], phi[b], amp) for b in range(B)]
    h = geo.shape.extent
    c = draws.uniform(seed, trials, "meat.composition", 3)
    lo, hi = spec.fat_cap_frac
    fat_z = h[2] - 2 * h[2] * (lo + (hi - lo) * c[:, 0])
    r = float(spec.bone_radius_frac) * 2 * float(h.min())
    bone_y = (2 * c[:, 1] - 1) * max(0.0, h[1] - 2 * r)
    bone_z = -h[2] + 2 * r + c[:, 2] * max(0.0, h[2] - 2 * r)  # the lower half
    ratios = np.array([spec.fat_density, spec.bone_density]) / float(spec.lean_density)
    return [
        DensityField(
            k[b], phi[b], amp, float(fat_z[b]), np.array([bone_y[b], bone_z[b], r]), ratios
        )
        for b in range(B)
    ]


def density_offsets(geo: CutGeometry, fields: list[DensityField]) -> np.ndarray:
    """The CoG offsets from the geometric centre (B, 3) of the fields on the cut's lumped
    points: sum_i rho_i x_i / sum_i rho_i (compiled, _offsets)."""
    B = len(fields)
    out = np.empty((B, 3))
    k = np.stack([f.k for f in fields])
    args = (
        np.ascontiguousarray(geo.axes),
        np.ascontiguousarray(geo.index),
        np.ascontiguousarray(geo.points, dtype=float),
        k,
        np.stack([f.phi for f in fields]),
        np.array([f.amplitude for f in fields]),
        np.array([f.fat_z for f in fields]),
        np.stack([f.bone for f in fields]),
        fields[0].ratios.astype(float),
    )
    on_threads(_offsets, B, *args, out)
    return out


def claw_jitter(spec: MeatParams, seed: int, trials) -> np.ndarray:
    """The trials' claw angles (B, n) deg: nominal + N(0, jitter^2) (stream "meat.claws")."""
    z = draws.normal(seed, trials, "meat.claws", int(spec.claws))
    return claw_angles(spec)[None] + float(spec.claw_jitter_deg) * z


def assemble_cuts(
    spec: MeatParams,
    geo: CutGeometry,
    fields: list[DensityField],
    offsets: np.ndarray,
    claws: np.ndarray,
) -> list[MeatCut]:
    """The MeatCuts of one geometry from their draws: density fields, CoG offsets (B, 3)
    and body-local claw points (B, n, 3); what they share (cut_constants) computed once."""
    mass, volume, cog0, nominal, surface = cut_constants(spec, geo)
    centre = (cog0 - offsets)[:, None]  # (B, 1, 3): each cut's rows as its own sum
    claws, nominal = claws + centre, nominal + centre
    shared = dict(mass=mass, volume=volume, dims=geo.dims, cog0=cog0, E=float(spec.E),
                  nu=float(spec.nu), shape=geo.shape, surface_offset0=surface)  # fmt: skip
    per_cut = zip(offsets, claws, fields, nominal, strict=True)
    return [
        MeatCut(density_offset=o, claws=c, density=f, nominal_claws=n, **shared)
        for o, c, f, n in per_cut
    ]


def cut_constants(spec: MeatParams, geo: CutGeometry) -> tuple:
    """(mass, volume, the initial CoG (3,), the nominal claw points (n, 3) body-local, the
    camera's surface offset (3,)) of a geometry: the same for every trial that shares it."""
    mass, volume = mass_and_volume(spec)
    nominal = claw_points(geo.shape, claw_angles(spec), float(spec.claw_height_frac))
    return mass, volume, from_cm(spec.initial_cog_cm), nominal, surface_offset(geo)


def build_cuts(spec: MeatParams, seed: int, trials, grid: int = 11) -> list[MeatCut]:
    """The cuts of the trials (B,): geometry, density field, CoG offset and claws."""
    trials = np.asarray(trials, dtype=np.int64)
    if spec.shape != "box":  # a drawn shape: the whole cut, trial by trial
        out = []
        for t in trials:
            geo = cut_geometry(spec, seed, int(t), grid)
            f = draw_fields(spec, geo, seed, [t])
            ang = claw_jitter(spec, seed, [t])[0]
            cl = claw_points(geo.shape, ang, float(spec.claw_height_frac))
            out += assemble_cuts(spec, geo, f, density_offsets(geo, f), cl[None])
        return out
    geo = cut_geometry(spec, seed, 0, grid)
    fields = draw_fields(spec, geo, seed, trials)
    half = np.broadcast_to(geo.shape.half, (len(trials), 3))
    local = box_claw_points(half, claw_jitter(spec, seed, trials), float(spec.claw_height_frac))
    return assemble_cuts(spec, geo, fields, density_offsets(geo, fields), local)


def build_meat(spec: MeatParams, seed: int = 0, trial: int = 0, grid: int = 11) -> MeatCut:
    """The cut of one trial (build_cuts of one)."""
    return build_cuts(spec, seed, [trial], grid)[0]


def surface_offset(geo: CutGeometry) -> np.ndarray:
    """Where a depth camera looking down (along -z) puts the centre of the upright cut, minus
    its geometric centre (3,), body frame: the centroid of its upward-facing surface, lowered
    along the cut's own vertical axis by half its height (the pipeline knows the gripper's
    pose, so a tilted cut is lowered along its tilted axis: the offset turns with the cut).
    A box: its top face, so the estimate is the geometric centre (0), and the camera's bias
    from the CoG is the density's offset; a blob: its topmost lumped points per column."""
    if geo.shape.kind == "box":
        return np.zeros(3)
    cols: dict = {}
    for p, ix in zip(geo.points, geo.index, strict=True):
        key = (ix[0], ix[1])
        if key not in cols or p[2] > cols[key][2]:
            cols[key] = p
    top = np.array(list(cols.values()))
    z = geo.points[:, 2]
    return top.mean(axis=0) - np.array([0.0, 0.0, (z.max() - z.min()) / 2])
