"""The meat cut: mass/volume, box geometry, zero-sum density perturbation and claw placement
(paper Section 3.1 and Table 1). Lengths in metres."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import List, Optional

import numpy as np
from numba import njit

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
    density_amplitude: float = param(0.04, ge=0, lt=1, doc="std of delta_rho / rho0 (zero-sum)")
    density_modes: int = param(6, ge=1, le=256, doc="smooth random Fourier modes in delta_rho")
    E: float = param(3.0e6, ge=1e2, le=1e10, unit="Pa", doc="Young's modulus (soft tissue)")
    nu: float = param(0.45, gt=0, lt=0.5, doc="Poisson's ratio")
    claws: int = param(6, ge=1, le=64)
    claw_angles_deg: Optional[List[float]] = param(
        None, nullable=True, unit="deg", doc="around the vertical axis; null = even"
    )
    claw_jitter_deg: float = param(12.0, ge=0, unit="deg", doc="seeded asymmetry per claw angle")
    claw_height_frac: float = param(0.6, gt=0, lt=1, doc="claw contact height / box height")
    initial_cog_cm: List[float] = param(
        [24.97, 20.01, 7.49], length=3, allowed="3 coordinates", unit="cm"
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


def make_shape(spec: MeatParams, dims: np.ndarray, rng: np.random.Generator) -> Shape:
    if spec.shape == "box":
        return Shape("box", dims / 2, np.zeros((0, 3)), np.zeros(0), 0.0)
    # An ellipsoid of the box's volume: semi-axes (6 / pi)^(1/3) times the half sides.
    half = dims / 2 * (6.0 / np.pi) ** (1.0 / 3.0)
    J = int(spec.blob_modes)
    blob = Shape(
        "blob",
        half,
        rng.normal(0.0, 2.0, size=(J, 3)),
        rng.uniform(0, 2 * np.pi, J),
        float(spec.blob_roughness),
    )
    # The modulation changes the volume: rescale so the blob has the spec's volume (counted
    # on a 48^3 grid over its bounding box).
    pts = cell_centres(2 * blob.extent, 48)
    vol = blob.inside(pts).mean() * float(np.prod(2 * blob.extent))
    scale = (float(np.prod(dims)) / vol) ** (1.0 / 3.0)
    return Shape("blob", half * scale, blob.k, blob.phi, blob.eps)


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
    """A smooth random relative density perturbation delta_rho / rho0: a sum of plane waves
    cos(k_j . x + phi_j), k (modes, 3) with |k| up to 2 pi / side, x box-local."""

    k: np.ndarray
    phi: np.ndarray
    amplitude: float

    def phases(self, points: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """k_j . x + phi_j at the points (N, 3): (N, modes) (into `out` if given)."""
        out = np.matmul(points, self.k.T, out=out)
        out += self.phi
        return out

    def relative(self, points: np.ndarray) -> np.ndarray:
        """delta_rho / rho0 at the lumped-mass points (N, 3) of a discretisation: the mean
        over the (equal-volume) points is subtracted, which enforces  integral delta_rho dV
        = 0  on that discretisation (paper Section 3.1: mass is preserved), and the result
        is scaled to standard deviation `amplitude` (relative_batch of one field)."""
        return relative_batch(self.phases(points)[None], np.array([self.amplitude]))[0]


def relative_batch(phases: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """DensityField.relative of B fields from their phases (B, N, modes) and amplitudes
    (B,): f = sum_j cos(phase_j), f -= mean f, f * amplitude / std f (unchanged if std is
    0) -> (B, N). Compiled and run on threads; numpy's own arithmetic (cos, and its order
    of summation; tested)."""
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


def draw_density(
    dims: np.ndarray, amplitude: float, modes: int, rng: np.random.Generator
) -> DensityField:
    k = rng.uniform(-1.0, 1.0, size=(modes, 3)) * (2.0 * np.pi / dims)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=modes)
    return DensityField(k, phi, float(amplitude))


def density_field(
    points: np.ndarray, dims: np.ndarray, amplitude: float, modes: int, rng: np.random.Generator
) -> np.ndarray:
    """A fresh field evaluated at `points` (N, 3): draw_density(...).relative(points)."""
    return draw_density(dims, amplitude, modes, rng).relative(points)


def cell_centres(dims: np.ndarray, n: int) -> np.ndarray:
    """Centres of an n^3 grid of equal cells filling the box centred at 0: (n^3, 3)."""
    axes = [(np.arange(n) + 0.5) / n * d - d / 2 for d in dims]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def claw_points(shape: Shape, angles_deg: np.ndarray, height_frac: float) -> np.ndarray:
    """Contact points (n, 3), body-local: where a horizontal ray at each angle around the
    vertical axis, at height (height_frac - 1/2) * 2 * half_z above the centre, leaves the
    shape (bisection on Shape.inside)."""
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
    same bisection, element by element."""
    th = np.deg2rad(angles_deg)
    d = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=2)
    z = (height_frac - 0.5) * 2 * half[:, 2]
    up = np.zeros((half.shape[0], 1, 3))
    up[:, 0, 2] = z
    lo = np.zeros(th.shape)
    hi = np.broadcast_to(2.0 * half.max(axis=1)[:, None], th.shape).copy()
    limit = (half + 1e-12)[:, None, :]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = np.all(np.abs(d * mid[..., None] + up) <= limit, axis=2)
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return d * lo[..., None] + up


@dataclass(frozen=True)
class CutGeometry:
    """What a cut's trials share unless the shape is drawn: box side lengths dims (3,), the
    shape, and its lumped-mass points inside (N, 3), body-local."""

    dims: np.ndarray
    shape: Shape
    points: np.ndarray


def cut_geometry(spec: MeatParams, rng: np.random.Generator, grid: int = 11) -> CutGeometry:
    """The cut's geometry (a blob's shape draws from rng; a box draws nothing)."""
    mass, volume = mass_and_volume(spec)
    dims = box_dims(volume, spec.aspect)
    shape = make_shape(spec, dims, rng)
    pts = cell_centres(2 * shape.extent, grid)
    return CutGeometry(dims, shape, pts[shape.inside(pts)])


def claw_angles(spec: MeatParams) -> np.ndarray:
    """The claws' nominal angles (deg): the given ones, or evenly spaced."""
    n = int(spec.claws)
    if spec.claw_angles_deg is not None:
        angles = np.asarray(spec.claw_angles_deg, dtype=float)
        if angles.shape != (n,):
            raise ValueError(f"meat.claw_angles_deg has {angles.size} angles for {n} claws")
        return angles
    return np.arange(n) * 360.0 / n


def draw_cut(
    spec: MeatParams, geo: CutGeometry, rng: np.random.Generator
) -> tuple[DensityField, np.ndarray, np.ndarray]:
    """A trial's density field, the CoG offset it causes and the jittered claw angles
    (draw_field_and_angles, then cut_offset)."""
    field, angles = draw_field_and_angles(spec, geo, rng)
    return field, cut_offset(spec, geo, field.relative(geo.points)), angles


def draw_field_and_angles(
    spec: MeatParams, geo: CutGeometry, rng: np.random.Generator
) -> tuple[DensityField, np.ndarray]:
    """A trial's random draws of its cut: the density field, then the claw angles."""
    field = draw_density(geo.dims, float(spec.density_amplitude), int(spec.density_modes), rng)
    angles = claw_angles(spec) + rng.normal(0.0, float(spec.claw_jitter_deg), size=int(spec.claws))
    return field, angles


def cut_offset(spec: MeatParams, geo: CutGeometry, rel: np.ndarray) -> np.ndarray:
    """The CoG offset r_c - centre = (1/M) sum_i m_i b_i of the density delta_rho / rho0
    = rel (N,) at the lumped points, m_i = M (1 + delta_i) / N: (3,)."""
    m_i = (1.0 + rel) * (mass_and_volume(spec)[0] / geo.points.shape[0])
    return m_i @ geo.points / m_i.sum()


def assemble_cut(
    spec: MeatParams, geo: CutGeometry, field: DensityField, offset: np.ndarray, claws: np.ndarray
) -> MeatCut:
    """The MeatCut from its draws and its body-local claw points (n, 3)."""
    mass, volume = mass_and_volume(spec)
    cog0 = from_cm(spec.initial_cog_cm)
    centre = cog0 - offset
    return MeatCut(
        mass,
        volume,
        geo.dims,
        cog0,
        offset,
        claws + centre,
        field,
        float(spec.E),
        float(spec.nu),
        geo.shape,
    )


def build_meat(spec: MeatParams, rng: np.random.Generator, grid: int = 11) -> MeatCut:
    """Sample one meat cut: its geometry, density field and claws (cut_geometry, draw_cut,
    claw_points)."""
    geo = cut_geometry(spec, rng, grid)
    field, offset, angles = draw_cut(spec, geo, rng)
    claws = claw_points(geo.shape, angles, float(spec.claw_height_frac))
    cut = assemble_cut(spec, geo, field, offset, claws)
    nominal = claw_points(geo.shape, claw_angles(spec), float(spec.claw_height_frac))
    return replace(cut, nominal_claws=nominal + cut.centre0)
