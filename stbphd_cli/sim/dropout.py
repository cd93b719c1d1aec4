"""F/T data-loss scenarios: a boolean availability mask (B, N) for B trials. A lost step loses
the force sample and with it the CoG observation, as in the paper's tests (Section 4.4).
A scenario is fn(spec, u) with u (B, N) the trials' uniforms (stream "dropout")."""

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
        4.0, ge=1, le=1e6, allowed="in [1, 1e6] (steps)", doc="mean burst length (burst only)"
    )


@DROPOUT.register("none")
def no_loss(spec: DropoutParams, u: np.ndarray) -> np.ndarray:
    return np.ones(u.shape, dtype=bool)


@DROPOUT.register("bernoulli")
def bernoulli(spec: DropoutParams, u: np.ndarray) -> np.ndarray:
    """Each step lost independently with probability `rate`."""
    return u >= float(spec.rate)


@DROPOUT.register("burst")
def gilbert_elliott(spec: DropoutParams, u: np.ndarray) -> np.ndarray:
    """Gilbert-Elliott two-state Markov channel (Gilbert 1960; Elliott 1963) with loss only in
    the bad state. Leaving bad has probability r = 1 / burst_len (mean burst length);
    entering it p = rate r / (1 - rate), so the stationary loss fraction p / (p + r) = rate.
    The chain starts from its stationary distribution."""
    rate = float(spec.rate)
    if rate == 0.0:
        return np.ones(u.shape, dtype=bool)
    r, p = burst_rates(spec)
    bad = np.empty(u.shape, dtype=bool)
    state = u[:, 0] < p / (p + r)  # the chain's stationary distribution
    bad[:, 0] = state
    for i in range(1, u.shape[1]):
        state = np.where(state, u[:, i] >= r, u[:, i] < p)
        bad[:, i] = state
    return ~bad


def burst_rates(spec: DropoutParams) -> tuple[float, float]:
    """(r, p) of the burst channel: leaving bad r = 1 / burst_len, entering p = rate r /
    (1 - rate), clipped to 1 (a rate the channel cannot reach then realises less)."""
    r = 1.0 / float(spec.burst_len)
    return r, min(1.0, float(spec.rate) * r / (1.0 - float(spec.rate)))


def stationary_loss(spec: DropoutParams) -> float:
    """The long-run fraction of lost steps of the scenario that runs: 0 for `none` (whatever
    `rate` says), `rate` for bernoulli, and for burst its chain's stationary p / (p + r) --
    `rate` unless p had to be clipped to 1 (rate > burst_len / (burst_len + 1): loss=0.9 with
    bursts of 4 realises 0.8). This, not the `loss` shorthand, labels a run's rows."""
    if spec.name == "none":
        return 0.0
    if spec.name == "burst" and float(spec.rate) > 0:
        r, p = burst_rates(spec)
        return p / (p + r)
    return float(spec.rate)
