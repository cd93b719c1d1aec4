"""Dynamics backends (registry.DYNAMICS): point_mass, fem, lattice. Each is a frozen
dataclass with `Params` (its config schema) and
    build(params, meat, plan, tau, rng) -> backend
    init(plan) -> state                 the grasp at rest relative to the gripper
    step(state, plan, tilt=None) -> state
and every state exposes the CoG r (3,), its velocity v (3,), and the claw wrench force,
torque (3,) applied over the step that led to it. Uses sim.meat and sim.gripper, nothing
else of the simulator."""
