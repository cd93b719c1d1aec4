"""Physical constants and the unit conversions of the config (SI inside; config keys that
are not SI say so in their name: `_cm`, `_cm2`, `_cm_s`, `_deg`). Written once, used
everywhere; each conversion is the exact floating-point operation the results depend on."""

from __future__ import annotations

import numpy as np

G = 9.81  # m/s^2 (Table 1: g = 9.81 N/kg)
GRAVITY = np.array([0.0, 0.0, -G])  # world frame, z up


def _array(x):
    """Numbers and arrays as they are; lists (and config lists) as float arrays."""
    return x if isinstance(x, (int, float, np.ndarray, np.number)) else np.asarray(x, dtype=float)


def from_cm(x):
    """cm -> m (x / 100; numbers, arrays or lists)."""
    return _array(x) / 100.0


def to_cm(x):
    """m -> cm (x * 100)."""
    return x * 100.0


def from_cm2(x):
    """cm^2 -> m^2 (x * 1e-4)."""
    return _array(x) * 1e-4


def pct(x, of):
    """x as a percentage of `of` (x / of * 100)."""
    return x / of * 100.0
