"""The chunk interface (dynamics/__init__.py) over bodies that step one at a time: the FEM
and lattice backends, whose every fine step is a sparse solve or a modal step of its own."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from stbphd_cli.dynamics import Fine
from stbphd_cli.sim.gripper import GripperPlan
from stbphd_cli.sim.meat import MeatCut

TARGETS = ("cog", "centroid", "surface")


@dataclass(frozen=True)
class PerTrial:
    """B bodies of the backend BODY (a class with build(params, meat, plan, dt), init(plan),
    step(state, plan, tilt) and cog_seconds(steps); its states expose r, v, force, torque,
    centroid and surface), each on its own plan."""

    BODY: ClassVar[type]
    bodies: tuple
    plans: tuple  # one GripperPlan per body

    @classmethod
    def chunk(cls, params, cuts: list[MeatCut], plan: GripperPlan, dt: float, seed, trials):
        plans = tuple(GripperPlan(plan.t, plan.p[b], plan.v, plan.a) for b in range(len(cuts)))
        bodies = tuple(cls.BODY.build(params, c, p, dt) for c, p in zip(cuts, plans, strict=True))
        return cls(bodies, plans)

    def fine_arrays(self, sees: str) -> tuple[Fine, dict]:
        B, n = len(self.bodies), self.plans[0].t.size - 1
        fine = Fine(np.empty((B, n + 1, 3)), np.empty((B, n + 1, 3)), np.empty((B, n, 3)))
        extra = {"torque": np.empty((B, n, 3)), "target": np.empty((B, n + 1, 3))}
        return fine, extra

    def start(self) -> list:
        return [body.init(plan) for body, plan in zip(self.bodies, self.plans, strict=True)]

    def record(self, fine: Fine, extra: dict, b: int, j: int, s: Any, sees: str) -> None:
        """Body b's state s at fine sample j (its force and torque over step j - 1)."""
        fine.cog[b, j], fine.vel[b, j] = s.r, s.v
        if j > 0:
            fine.force[b, j - 1], extra["torque"][b, j - 1] = s.force, s.torque
        extra["target"][b, j] = s.r if sees == "cog" else getattr(s, sees)

    def advance(self, states: list, fine: Fine, extra: dict, j0: int, j1: int, tilt, sees: str):
        """Fine steps j0 .. j1 - 1 of every body, tilted by tilt (B, 2) rad (None: upright)."""
        for b, (body, plan) in enumerate(zip(self.bodies, self.plans, strict=True)):
            for j in range(j0, j1):
                states[b] = body.step(states[b], plan, None if tilt is None else tilt[b])
                self.record(fine, extra, b, j + 1, states[b], sees)

    def integrate(self, sees: str) -> tuple[Fine, dict]:
        """The open-loop fine trajectory of every body, with its torque and camera target."""
        fine, extra = self.fine_arrays(sees)
        states = self.start()
        for b, s in enumerate(states):
            self.record(fine, extra, b, 0, s, sees)
        self.advance(states, fine, extra, 0, self.plans[0].t.size - 1, None, sees)
        return fine, extra

    def cog_seconds(self, steps: int) -> np.ndarray:
        return np.array([body.cog_seconds(steps) for body in self.bodies])
