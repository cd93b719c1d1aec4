"""The meat cut: mass/volume, box geometry, zero-sum density perturbation and claw placement
(paper Section 3.1 and Table 1). Lengths in metres."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2 (Table 1: g = 9.81 N/kg)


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

    @property
    def centre0(self) -> np.ndarray:
        """Geometric centre of the box at grasp."""
        return self.cog0 - self.density_offset

    @property
    def grip_centre0(self) -> np.ndarray:
        """Mean claw contact point at grasp: where the gripper holds the cut."""
        return self.claws.mean(axis=0)


def mass_and_volume(spec: DictConfig) -> tuple[float, float]:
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

    def relative(self, points: np.ndarray) -> np.ndarray:
        """delta_rho / rho0 at the lumped-mass points (N, 3) of a discretisation: the mean
        over the (equal-volume) points is subtracted, which enforces  integral delta_rho dV
        = 0  on that discretisation (paper Section 3.1: mass is preserved), and the result
        is scaled to standard deviation `amplitude`."""
        f = np.cos(points @ self.k.T + self.phi).sum(axis=1)
        f -= f.mean()
        std = f.std()
        return f * (self.amplitude / std) if std > 0 else f


def draw_density(dims: np.ndarray, amplitude: float, modes: int, rng: np.random.Generator) -> DensityField:
    k = rng.uniform(-1.0, 1.0, size=(modes, 3)) * (2.0 * np.pi / dims)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=modes)
    return DensityField(k, phi, float(amplitude))


def density_field(points: np.ndarray, dims: np.ndarray, amplitude: float, modes: int,
                  rng: np.random.Generator) -> np.ndarray:
    """A fresh field evaluated at `points` (N, 3): draw_density(...).relative(points)."""
    return draw_density(dims, amplitude, modes, rng).relative(points)


def cell_centres(dims: np.ndarray, n: int) -> np.ndarray:
    """Centres of an n^3 grid of equal cells filling the box centred at 0: (n^3, 3)."""
    axes = [(np.arange(n) + 0.5) / n * d - d / 2 for d in dims]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def claw_points(dims: np.ndarray, angles_deg: np.ndarray, height_frac: float) -> np.ndarray:
    """Contact points (n, 3), box-local: where a ray at each angle around the vertical axis
    leaves the box's side faces, at height (height_frac - 1/2) * dz above the centre."""
    th = np.deg2rad(angles_deg)
    d = np.stack([np.cos(th), np.sin(th)], axis=1)
    half = dims[:2] / 2
    # Distance along each ray to the first side face it meets.
    with np.errstate(divide="ignore"):
        s = np.min(np.where(np.abs(d) > 1e-12, half / np.abs(d), np.inf), axis=1)
    xy = d * s[:, None]
    z = np.full((len(th), 1), (height_frac - 0.5) * dims[2])
    return np.hstack([xy, z])


def build_meat(spec: DictConfig, rng: np.random.Generator, grid: int = 11) -> MeatCut:
    """Sample one meat cut: the density field on a grid^3 lumped-mass grid gives the CoG
    offset r_c - centre = (1/M) sum_i m_i b_i with m_i = (rho0 + delta_rho_i) V / grid^3."""
    mass, volume = mass_and_volume(spec)
    dims = box_dims(volume, spec.aspect)
    pts = cell_centres(dims, grid)
    field = draw_density(dims, float(spec.density_amplitude), int(spec.density_modes), rng)
    rel = field.relative(pts)
    m_i = (1.0 + rel) * (mass / pts.shape[0])
    offset = m_i @ pts / m_i.sum()
    n = int(spec.claws)
    if spec.claw_angles_deg is not None:
        angles = np.asarray(spec.claw_angles_deg, dtype=float)
        if angles.shape != (n,):
            raise ValueError(f"meat.claw_angles_deg has {angles.size} angles for {n} claws")
    else:
        angles = np.arange(n) * 360.0 / n
    angles = angles + rng.normal(0.0, float(spec.claw_jitter_deg), size=n)
    cog0 = np.asarray(spec.initial_cog_cm, dtype=float) / 100.0
    centre = cog0 - offset
    claws = claw_points(dims, angles, float(spec.claw_height_frac)) + centre
    return MeatCut(mass, volume, dims, cog0, offset, claws, field, float(spec.E), float(spec.nu))
