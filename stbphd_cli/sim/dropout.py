"""F/T data-loss scenarios: a boolean availability mask (N,) per trial. A lost step loses the
force sample and with it the CoG observation, as in the paper's tests (Section 4.4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stbphd_cli.fields import param
from stbphd_cli.registry import DROPOUT


@dataclass
class DropoutParams:
    """F/T data loss. A lost step loses the force sample and the CoG observation."""

    name: str = "bernoulli"
    rate: float = param(0.05, ge=0, lt=1, doc="long-run fraction of lost steps")
    burst_len: float = param(
        4.0, ge=1, allowed=">= 1 (steps)", doc="mean burst length (burst only)"
    )


@DROPOUT.register("none")
def no_loss(spec: DropoutParams, n: int, rng: np.random.Generator) -> np.ndarray:
    return np.ones(n, dtype=bool)


@DROPOUT.register("bernoulli")
def bernoulli(spec: DropoutParams, n: int, rng: np.random.Generator) -> np.ndarray:
    """Each step lost independently with probability `rate`."""
    return rng.random(n) >= float(spec.rate)


@DROPOUT.register("burst")
def gilbert_elliott(spec: DropoutParams, n: int, rng: np.random.Generator) -> np.ndarray:
    """Gilbert-Elliott two-state Markov channel (Gilbert 1960; Elliott 1963) with loss only in
    the bad state. Leaving bad has probability r = 1 / burst_len (mean burst length);
    entering it p = rate r / (1 - rate), so the stationary loss fraction p / (p + r) = rate.
    The chain starts from its stationary distribution."""
    rate = float(spec.rate)
    if rate == 0.0:
        return np.ones(n, dtype=bool)
    r = 1.0 / float(spec.burst_len)
    p = min(1.0, rate * r / (1.0 - rate))
    u = rng.random(n)
    bad = np.empty(n, dtype=bool)
    state = u[0] < rate
    bad[0] = state
    for i in range(1, n):
        state = (u[i] >= r) if state else (u[i] < p)
        bad[i] = state
    return ~bad


def stationary_loss(spec: DropoutParams) -> float:
    """The long-run fraction of lost steps of the scenario that runs: 0 for `none` (whatever
    `rate` says), `rate` for bernoulli and for burst (its chain is built to that stationary
    rate). This, not the `loss` shorthand, labels a run's rows."""
    return 0.0 if spec.name == "none" else float(spec.rate)
