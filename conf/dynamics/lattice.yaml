# The paper's lumped-mass lattice (Section 3.1): 18-neighbour central springs (so nu = 0.25),
# with the FEM backend's mass, claws and implicit time stepping (stbphd_cli/dynamics/fem.py).
defaults:
  - /dynamics_lattice_schema@_here_
  - _self_
name: lattice
nodes: 9
claw_radius_cm: 3.0
claw_stiffness_n_m: 2.0e4
damping_ratio: 0.7
gravity: true
cache_dir: outputs/cache
