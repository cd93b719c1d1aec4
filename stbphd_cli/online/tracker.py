"""The online Tracker: any registered filter behind one per-update call (docs/online.md).

    trk = Tracker("stb_phd", mass_kg=5.74)      # SI keywords, the CLI's ranges
    trk.warmup()                                 # load / compile everything an update needs
    est = trk.update(t_s, force_n=F, cog_m=z, orientation_xyzw=q)

Each update is one step of the filter's own compiled chunk kernel (filters/compiled/) with
tau = t_s - the previous update's time: the kernels build F = [[I, tau I], [0, I]], G and
Q = q G G^T from the tau of each call (compiled/algebra.py: cog_structure, process_noise), so
variable steps are the kernel's arithmetic, not an approximation. The glue (wrench to world
force, control input, observation) and the read-out of the estimate run in the same compiled
call (online/kernels.py), which releases the GIL.

Initialisation: the first update that carries cog_m starts the state at [cog_m, v0]
(v0 the config's lift speed, as a recording without a prior starts) with the filter's prior
covariance, at that update's time; its force is not used. Or a prior (prior_state, prior_t_s)
given to the constructor.

Late camera frames: the inputs of the last `buffer_s` seconds and a snapshot of the state
every SNAPSHOT_EVERY updates are kept; a frame older than the last update (cog_m without a
force, t_s <= the last time) restores the newest snapshot before it and replays the updates
since with the frame in its place -- the same numbers as had it arrived in order (tested). A
frame at the time of an update joins that update's observations.
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

import stbphd_cli.online.build as build
from stbphd_cli.filters.compiled import ChunkInputs, ChunkOutputs
from stbphd_cli.online.estimate import Estimate
from stbphd_cli.online.inputs import (
    MAX_OBS,
    History,
    observations,
    pack,
    quaternion,
    vec3,
)
from stbphd_cli.online.kernels import RES, UPDATES, Online

BUFFER_MAX_S = 60.0


def _time(t_s: Any) -> float:
    try:
        return float(t_s)
    except (TypeError, ValueError):
        raise ValueError(f"t_s={t_s!r}: must be a time in seconds (a number)") from None


NO3 = (0.0, 0.0, 0.0)
NO4 = (0.0, 0.0, 0.0, 1.0)


class Tracker:
    """The CoG of a held cut from a live wrench, camera and pose (module docstring).

    Tracker(filter="stb_phd", mass_kg=..., **params): every parameter of the filter by its
    config name in SI units (init_pos_std_m, gamma, reference_anchor, ...), plus
    force_std_n, obs_var_m2 (3,), initial_speed_m_s, force_sign, force_bias_n (3,),
    wrench_frame, seed; each checked against the CLI's range (ValueError naming it).
    STB-PHD's reference_anchor defaults to `posterior` here (no drift on long streams);
    Tracker.from_config takes the CLI's keys and defaults as they are.
    Keyword-only: prior_state (6,) with prior_t_s, buffer_s (late frames, <= 60 s),
    sensor_orientation_xyzw (the F/T sensor's fixed orientation when updates carry none).
    One thread at a time per Tracker; Trackers on other threads run in parallel."""

    def __init__(
        self,
        filter: str = "stb_phd",
        mass_kg: float | None = None,
        *,
        prior_state: Sequence[float] | None = None,
        prior_t_s: float | None = None,
        buffer_s: float = 1.0,
        sensor_orientation_xyzw: Sequence[float] | None = None,
        **params: Any,
    ) -> None:
        q = None if sensor_orientation_xyzw is None else quaternion(sensor_orientation_xyzw)
        self._start(
            build.from_keywords(filter, mass_kg, params, q), prior_state, prior_t_s, buffer_s
        )

    @classmethod
    def from_config(
        cls,
        overrides: Sequence[str] = (),
        *,
        prior_state: Sequence[float] | None = None,
        prior_t_s: float | None = None,
        buffer_s: float = 1.0,
        sensor_orientation_xyzw: Sequence[float] | None = None,
    ) -> "Tracker":
        """A Tracker of `stbphd run source=recording`'s config with these overrides (the
        CLI's keys and defaults, e.g. ["filter=gm_phd", "mass=5.74"]); the wrench glue from
        recording.force_sign, force_bias_n, wrench_frame and sensor_rotation_rpy_deg."""
        q = None if sensor_orientation_xyzw is None else quaternion(sensor_orientation_xyzw)
        return cls.from_setup(build.from_overrides(overrides, q), prior_state, prior_t_s, buffer_s)

    @classmethod
    def from_setup(cls, setup: build.Setup, prior_state=None, prior_t_s=None, buffer_s=1.0):
        """A Tracker of a built Setup (online/build.py)."""
        self = cls.__new__(cls)
        self._start(setup, prior_state, prior_t_s, buffer_s)
        return self

    # --- construction -----------------------------------------------------------------

    def _start(self, setup: build.Setup, prior_state, prior_t_s, buffer_s) -> None:
        buffer_s = float(buffer_s)
        if not 0.0 <= buffer_s <= BUFFER_MAX_S:
            raise ValueError(f"buffer_s={buffer_s}: must be in [0, {BUFFER_MAX_S:g}] s")
        kernel = type(setup.filt).KERNEL
        if kernel not in UPDATES:
            raise ValueError(
                f"filter={setup.name}: no online driver for its kernel (online/kernels.py)"
            )
        self.setup, self.buffer_s = setup, buffer_s
        self._update_fn, self._k = UPDATES[kernel], setup.filt.constants()
        # no camera frame in an update: no detection test (p_D = 0), not a missed detection
        fields = getattr(self._k, "_fields", ())
        self._k_noframe = self._k._replace(p_detect=0.0) if "p_detect" in fields else self._k
        st = setup.filt.initial_state(np.zeros((1, 6)), setup.P0, setup.seeds)
        self._buf, self._st = pack(st)
        self._inp = ChunkInputs(
            np.zeros((1, 1, 3)), np.zeros((1, 1), dtype=np.bool_), np.zeros((MAX_OBS, 3)),
            np.zeros((1, 2), dtype=np.int64), setup.noise.reshape(1, 2).copy(), setup.seeds,
        )  # fmt: skip
        self._out = ChunkOutputs.empty(1, 1, 1)
        self._g, self._res, self._stb = setup.glue, np.full(RES, np.nan), setup.stb
        self._call = None  # the compiled update's entry point, once resolved
        self._ctx = Online(self._st, self._inp, self._k, self._k_noframe, self._out, self._g,
                           self._res)  # fmt: skip
        self._history = History(self._buf, buffer_s)
        self._prior = None
        if prior_state is not None or prior_t_s is not None:
            m0 = np.asarray(prior_state if prior_state is not None else [], dtype=float)
            if prior_t_s is None or m0.shape != (6,) or not np.isfinite(m0).all():
                raise ValueError(
                    "prior_state, prior_t_s: give both, 6 finite numbers [r (m), v (m/s)] and "
                    f"the prior's time (s); got {m0.tolist()} at {prior_t_s!r}"
                )
            self._prior = (float(prior_t_s), m0)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next update starts it again (from the constructor's prior,
        or from the first update with cog_m)."""
        self._t = None  # the time of the state (s): of the last update it holds
        self._seen = -math.inf  # the latest time an update was given
        self._history.clear()
        if self._prior is not None:
            self._initialise(*self._prior)

    def _initialise(self, t: float, m0: np.ndarray) -> None:
        st0 = self.setup.filt.initial_state(m0[None], self.setup.P0, self.setup.seeds)
        for dst, src in zip(self._st, st0, strict=True):
            dst[...] = src
        self._t = t
        self._history.snapshot(t)

    @property
    def filter(self) -> str:
        """The registry name of the filter."""
        return self.setup.name

    @property
    def initialised(self) -> bool:
        return self._t is not None

    @property
    def time_s(self) -> float | None:
        """The time of the last update the state holds (s), None before initialisation."""
        return self._t

    def warmup(self) -> float:
        """Load (on a fresh install: compile, ~40 s once) the compiled update and run every
        path of an update -- force and frame, force only, lost sample, frame only, a pose, a
        NaN force, a late frame -- on a throw-away copy of the state, so that the first real
        update costs what the others do. The tracker is left as it was. Returns seconds."""
        t0 = time.perf_counter()
        saved = (self._history.save(), self._t, self._seen)
        try:
            x0 = np.asarray(self.setup.job.filt.model.x0_known, dtype=float)
            if self._t is None:
                self._initialise(0.0, x0)
            base, cog = self._t, tuple(x0[:3].tolist())
            hold = (0.0, 0.0, float(self._g[0]) * 9.81)
            paths = [(hold, cog, None), (hold, None, None), (None, None, None), (None, cog, None),
                     (hold, cog, (0.0, 0.0, 0.0, 1.0)), ((math.nan,) * 3, None, None)]  # fmt: skip
            for i, (f, c, q) in enumerate(paths * 4):
                self.update(base + 1e-3 * (i + 1), force_n=f, cog_m=c, orientation_xyzw=q)
            self.update(base + 1e-3 * 20.5, cog_m=cog)  # a late frame
        finally:
            self._history.restore(saved[0])
            self._t, self._seen = saved[1:]
        if self._t is not None:  # one more step on the real state, undone: its memory warm
            t = self._t
            self._step(t + 1e-3, (0.0, 0.0, float(self._g[0]) * 9.81), None, None)
            self._history.restore(saved[0])
            self._t = t
        return time.perf_counter() - t0

    # --- the update -----------------------------------------------------------------------

    def update(
        self,
        t_s: float,
        force_n: Sequence[float] | None = None,
        cog_m: Sequence[float] | None = None,
        orientation_xyzw: Sequence[float] | None = None,
    ) -> Estimate:
        """The estimate at t_s (s) after this update: force_n (3,) N the F/T force in the
        sensor frame (None, or any NaN: a lost sample), cog_m (3,) or (M, 3) m a camera CoG
        in the world (None: no frame), orientation_xyzw (4,) the sensor's orientation in the
        world, ROS order (None: the fixed one). ValueError naming the argument for a wrong
        shape, a NaN position or orientation, time going backwards, a frame older than the
        buffer."""
        t = t_s if type(t_s) is float else _time(t_s)
        if not -math.inf < t < math.inf:
            raise ValueError(f"t_s={t_s!r}: must be a finite time (s)")
        # fast paths for a (3,) array or 3-tuple and a (4,) array or 4-tuple: numbers, the
        # norm and NaN are checked in the compiled call (_step); anything else here
        f = force_n
        if f is not None and not (type(f) is tuple and len(f) == 3):
            if type(f) is np.ndarray and f.shape == (3,):
                f = f.tolist()
            else:
                f = vec3(f, "force_n", finite=False)  # a NaN is a lost sample
        c = None if cog_m is None else observations(cog_m)
        q = orientation_xyzw
        if q is not None and not (type(q) is tuple and len(q) == 4):
            q = q.tolist() if type(q) is np.ndarray and q.shape == (4,) else quaternion(q)
        if self._t is not None and t > self._t:
            self._seen = t
            self._step(t, f, q, c)
            self._history.add((t, f, q, c))
            return Estimate(t, self._res.copy(), self._stb)
        if self._t is None:
            return self._first(t, c)
        if f is None and c is not None:
            return self._late(t, c)
        raise ValueError(
            f"t_s={t!r}: not after the last update ({self._t!r} s); only a camera frame "
            f"(cog_m without force_n) may be late, by at most buffer_s={self.buffer_s:g} s"
        )

    def _first(self, t: float, c) -> Estimate:
        """Before initialisation: the first update with cog_m starts the state at its time
        (a late first frame too: nothing before it was used)."""
        if not c:  # no frame, or a frame that saw nothing
            if t < self._seen:
                raise ValueError(f"t_s={t!r}: before the previous update ({self._seen!r} s)")
            self._seen = t
            return Estimate.invalid(t, self._stb)
        self._seen = max(self._seen, t)
        m0 = np.concatenate([c[0], self.setup.v0])
        self._initialise(t, m0)
        r = Estimate.invalid(t, self._stb)._r
        r[0:6], r[6:42], r[47:49] = m0, self.setup.P0.ravel(), 1.0
        return Estimate(t, r, self._stb)

    def _step(self, t: float, f, q, c) -> None:
        """One kernel step from the state's time to t with the update's inputs."""
        n, (cx, cy, cz) = (-1, NO3) if c is None else (len(c), c[0] if c else NO3)
        for i in range(1, n):
            self._inp.obs[i] = c[i]
        fx, fy, fz = NO3 if f is None else f
        qx, qy, qz, qw = NO4 if q is None else q
        args = (self._ctx, t - self._t, fx, fy, fz, f is not None, qx, qy, qz, qw,
                q is not None, cx, cy, cz, n)  # fmt: skip
        if self._call is None:  # the first call: checked in full (the dispatcher compiles)
            _ = f is None or vec3(f, "force_n", finite=False), q is None or quaternion(q)
            ok = self._resolve(args)
        else:
            try:
                ok = self._call(*args)
            except TypeError:  # not numbers (nothing ran): the checks name the argument
                _ = f is None or vec3(f, "force_n", finite=False), q is None or quaternion(q)
                raise
        if not ok:  # the pose is not a unit quaternion (nothing ran)
            quaternion(q)
            raise ValueError(f"orientation_xyzw={q!r}: not a unit quaternion")
        self._t = t

    def _resolve(self, args: tuple) -> bool:
        """Run the step through the dispatcher (it compiles, or loads numba's cache), then
        keep the compiled entry point of these argument types: calling it skips the
        dispatcher's type resolution (~1 us) and releases the GIL as the dispatcher's call
        does."""
        fn = self._update_fn
        ok = fn(*args)
        try:
            self._call = fn.overloads[tuple(fn.typeof_pyval(a) for a in args)].entry_point
        except (KeyError, AttributeError):  # numba's internals changed: keep the dispatcher
            self._call = fn
        return ok

    def _late(self, t: float, c) -> Estimate:
        """A camera frame at t <= the last update's time: replay from the newest snapshot
        before t with the frame in its place (joined to an update at the same time)."""
        if t < self._t - self.buffer_s:
            raise ValueError(
                f"t_s={t!r}: the camera frame is {self._t - t:.6g} s older than the last "
                f"update, beyond buffer_s={self.buffer_s:g} s"
            )
        same = [r for r in self._history.records if r[0] == t]
        if same and len(same[0][3] or ()) + len(c) > MAX_OBS:
            raise ValueError(f"cog_m: more than {MAX_OBS} camera observations at t_s={t!r}")
        t_snap, replay = self._history.rewind(t)
        j = next((k for k, r in enumerate(replay) if r[0] >= t), len(replay))
        if j < len(replay) and replay[j][0] == t:
            tr, f, q, c0 = replay[j]
            replay[j] = (tr, f, q, (c0 or ()) + c)
        else:
            replay.insert(j, (t, None, None, c))
        self._t = t_snap
        for rec in replay:
            self._step(*rec)
            self._history.add(rec)
        return Estimate(self._t, self._res.copy(), self._stb)
