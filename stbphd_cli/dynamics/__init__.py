"""Dynamics backends: each follows init(meat, plan, rng) -> state and
step(state, plan, k) -> state, and exposes the CoG, velocity and claw wrench on its state."""
