"""Samples onto the filter's grid t0 + k tau, k >= 1 (docs/recordings.md, "Timing").

A recording at the filter's rate is placed row by row (`to_grid`, interpolated across short
gaps with recording.resample); one sampled faster is decimated the way an F/T driver hands
samples over at a lower rate (`decimate`): each step gets the mean (or the last) of the
samples received during it.
"""

from __future__ import annotations

import numpy as np

FAST = 0.9  # a median sample period below FAST * tau is decimated (the grid's tolerance is 10 %)


def to_grid(
    t: np.ndarray, values: np.ndarray, tau: float, resample: bool, t0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place rows on the grid t0 + k tau, k >= 1: (grid times (N,), values (N, C) NaN where
    lost, available (N,)). With `resample`, grid points between two rows less than 1.5 tau
    apart are linearly interpolated; wider gaps stay lost (no fabricated samples)."""
    k = np.round((t - t0) / tau).astype(int) - 1
    n = int(k[-1]) + 1
    grid = t0 + (np.arange(n) + 1) * tau
    out = np.full((n, values.shape[1]), np.nan)
    avail = np.zeros(n, dtype=bool)
    if not resample:
        out[k], avail[k] = values, True
        return grid, out, avail
    for j in range(n):
        i = int(np.searchsorted(t, grid[j]))
        if i < t.size and abs(t[i] - grid[j]) < 1e-9:
            out[j], avail[j] = values[i], True
        elif 0 < i < t.size and t[i] - t[i - 1] < 1.5 * tau:
            a = (grid[j] - t[i - 1]) / (t[i] - t[i - 1])
            out[j], avail[j] = (1 - a) * values[i - 1] + a * values[i], True
    return grid, out, avail


def step_of(t: np.ndarray, tau: float, t0: float) -> np.ndarray:
    """The step j (N,) each sample falls in: t in (t0 + j tau, t0 + (j+1) tau], the step
    that ends at grid time t0 + (j+1) tau (a sample on a boundary belongs to the step it
    ends; 1e-9 of a step absorbs the rounding of t0 + j tau)."""
    return np.ceil((t - t0) / tau - 1e-9).astype(int) - 1


def decimate(
    t: np.ndarray, values: np.ndarray, tau: float, t0: float, how: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples t (N,) faster than tau onto the grid t0 + (j+1) tau: per step j and column,
    the mean (how="mean") or the last (how="last") of the finite values of the samples in
    the step (step_of), NaN where it has none; available where the step holds a sample.
    A last step that ends after the recording (beyond half a sample period) is left out:
    a driver hands a step over when it is complete. Returns (grid (J,), values (J, C),
    available (J,))."""
    k = step_of(t, tau, t0)
    n = int(k[-1]) + 1
    half = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if t0 + n * tau > t[-1] + half + 1e-9 * tau:
        n -= 1
    keep = k < n
    k, values = k[keep], values[keep]
    grid = t0 + (np.arange(n) + 1) * tau
    avail = np.bincount(k, minlength=n) > 0
    out = np.full((n, values.shape[1]), np.nan)
    for c in range(values.shape[1]):
        ok = np.isfinite(values[:, c])
        kc, vc = k[ok], values[ok, c]
        count = np.bincount(kc, minlength=n)
        has = count > 0
        if how == "mean":
            out[has, c] = np.bincount(kc, weights=vc, minlength=n)[has] / count[has]
        else:
            last = np.full(n, -1)
            np.maximum.at(last, kc, np.arange(kc.size))
            out[has, c] = vc[last[has]]
    return grid, out, avail
