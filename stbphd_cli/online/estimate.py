"""What Tracker.update returns: the estimate at one time, SI units, world frame (z up)."""

from __future__ import annotations

import numpy as np

from stbphd_cli.online.kernels import COV, FIRED, KL, N_EST, POS, REF, RES, USED, VALID, VEL


class Estimate:
    """The CoG estimate of one update (docs/online.md).

    t_s           the update's time (s)
    position_m    (3,) the CoG (m); NaN when not valid
    velocity_m_s  (3,) its velocity (m/s); NaN when not valid
    covariance    (6, 6) of [position, velocity] (m^2, m^2/s, m^2/s^2); NaN when not valid
    valid         whether the filter holds an estimate (initialised, extracted, covariance
                  positive definite)
    force_used    whether the update's force sample entered (False: none given, or NaN --
                  a lost sample)
    n_estimates   how many estimates the filter extracted (a multi-target filter may hold
                  more than one; position_m is the heaviest)
    reference_m   (3,) STB-PHD's physics reference at this step; None for other filters
    kl            STB-PHD's D_KL(G_pre || N(r_ref, R)) (nats); None for other filters
    compensated   whether STB-PHD's compensation fired; None for other filters

    The arrays are views of one private copy: they do not change when the tracker moves on.
    """

    __slots__ = ("t_s", "_r", "_stb")

    def __init__(self, t_s: float, r: np.ndarray, stb: bool = False) -> None:
        self.t_s = t_s
        self._r = r
        self._stb = stb

    @classmethod
    def invalid(cls, t_s: float, stb: bool = False) -> "Estimate":
        r = np.full(RES, np.nan)
        r[VALID] = r[USED] = r[N_EST] = r[FIRED] = 0.0
        return cls(t_s, r, stb)

    @property
    def raw(self) -> np.ndarray:
        """All of it as one array (RES,), the layout of online/kernels.py."""
        return self._r

    @property
    def position_m(self) -> np.ndarray:
        return self._r[POS : POS + 3]

    @property
    def velocity_m_s(self) -> np.ndarray:
        return self._r[VEL : VEL + 3]

    @property
    def covariance(self) -> np.ndarray:
        return self._r[COV : COV + 36].reshape(6, 6)

    @property
    def valid(self) -> bool:
        return bool(self._r[VALID])

    @property
    def force_used(self) -> bool:
        return bool(self._r[USED])

    @property
    def n_estimates(self) -> int:
        return int(self._r[N_EST])

    @property
    def reference_m(self) -> np.ndarray | None:
        return self._r[REF : REF + 3] if self._stb else None

    @property
    def kl(self) -> float | None:
        return float(self._r[KL]) if self._stb else None

    @property
    def compensated(self) -> bool | None:
        return bool(self._r[FIRED]) if self._stb else None

    def __repr__(self) -> str:
        if not self.valid:
            return f"Estimate(t_s={self.t_s!r}, valid=False)"
        p, v = np.round(self.position_m, 6).tolist(), np.round(self.velocity_m_s, 6).tolist()
        return f"Estimate(t_s={self.t_s!r}, position_m={p}, velocity_m_s={v}, valid=True)"
