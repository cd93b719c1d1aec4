"""Every trial's generators, as sim.scenario.trial_rngs makes them, for many trials at once.

trial_rngs(seed, trial) spawns one numpy SeedSequence child per stage from
SeedSequence([seed, trial]) and seeds a PCG64 with each: ~170 us a trial, more than the
rest of a batched trial. TrialStreams computes the same PCG64 states for a whole range of
trials with numpy's SeedSequence algorithm vectorised over trials (O'Neill's seed_seq
hash as numpy's bit_generator.pyx implements it; PCG64's seeding as numpy's pcg64.c does)
and re-seeds one Generator per stage with them, trial after trial. The tests compare every
state with numpy's own for many seeds and trials.
"""

from __future__ import annotations

import numpy as np

# numpy/random/bit_generator.pyx
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_POOL = 4
_M32 = 0xFFFFFFFF
# numpy/random/src/pcg64: PCG_DEFAULT_MULTIPLIER_128
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M128 = (1 << 128) - 1


def _words(n: int) -> list[int]:
    """numpy's _int_to_uint32_array: little-endian 32-bit words ([0] for 0)."""
    if n < 0:
        raise ValueError("seeds and trial numbers are non-negative")
    out = [] if n else [0]
    while n > 0:
        out.append(n & _M32)
        n >>= 32
    return out


def _hashmix(value: np.ndarray, h: list[int]) -> np.ndarray:
    value = value ^ np.uint32(h[0])
    h[0] = (h[0] * _MULT_A) & _M32
    value = value * np.uint32(h[0])
    return value ^ (value >> np.uint32(16))


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
    return r ^ (r >> np.uint32(16))


def seed_words(seed: int, trials: np.ndarray, child: int) -> np.ndarray:
    """generate_state(4, uint64) of SeedSequence([seed, t]).spawn(...)[child] for every t of
    `trials` (T,): (T, 4) uint64."""
    trials = np.asarray(trials, dtype=np.int64)
    if trials.size and (trials.min() < 0 or trials.max() > _M32):
        raise ValueError("trial numbers must lie in [0, 2^32)")
    T = trials.size
    run = [np.full(T, w, dtype=np.uint32) for w in _words(int(seed))]
    run.append(trials.astype(np.uint32))
    run += [np.zeros(T, dtype=np.uint32)] * max(0, _POOL - len(run))
    entropy = run + [np.full(T, w, dtype=np.uint32) for w in _words(child)]
    with np.errstate(over="ignore"):
        h = [_INIT_A]
        pool = [
            _hashmix(entropy[i] if i < len(entropy) else np.zeros(T, np.uint32), h)
            for i in range(_POOL)
        ]
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    pool[dst] = _mix(pool[dst], _hashmix(pool[src], h))
        for src in range(_POOL, len(entropy)):
            for dst in range(_POOL):
                pool[dst] = _mix(pool[dst], _hashmix(entropy[src], h))
        hb = _INIT_B
        state = np.empty((T, 8), dtype=np.uint32)
        for i in range(8):
            v = pool[i % _POOL] ^ np.uint32(hb)
            hb = (hb * _MULT_B) & _M32
            v = v * np.uint32(hb)
            state[:, i] = v ^ (v >> np.uint32(16))
    return state.view("<u8").reshape(T, 4)


def pcg64_state(words: np.ndarray) -> dict:
    """PCG64's state after seeding with the 4 uint64 words of generate_state(4)."""
    w = [int(x) for x in words]
    init_state, init_seq = (w[0] << 64) | w[1], (w[2] << 64) | w[3]
    inc = ((init_seq << 1) | 1) & _M128
    s = inc  # state 0, one step
    s = (s + init_state) & _M128
    s = (s * _PCG_MULT + inc) & _M128
    return {
        "bit_generator": "PCG64",
        "state": {"state": s, "inc": inc},
        "has_uint32": 0,
        "uinteger": 0,
    }


class TrialStreams:
    """The generators trial_rngs(seed, t) gives, for the trials of `trials` one after the
    other: streams(i) re-seeds one Generator per stage to trial trials[i] and returns them
    (the same objects each time: use them before asking for the next trial). `names` are
    the stages in spawn order (scenario.STREAMS), `used` those to make (default all)."""

    def __init__(self, seed: int, trials, names: tuple[str, ...], used=None):
        used = names if used is None else used
        trials = np.asarray(trials)
        self.words = {name: seed_words(seed, trials, names.index(name)) for name in used}
        self.gens = {name: np.random.Generator(np.random.PCG64(0)) for name in used}

    def __call__(self, i: int) -> dict[str, np.random.Generator]:
        for name, g in self.gens.items():
            g.bit_generator.state = pcg64_state(self.words[name][i])
        return self.gens
