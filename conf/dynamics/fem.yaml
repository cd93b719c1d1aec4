# Linear-elastic FEM body (scikit-fem hexahedra), full implicit solve, claws as physical
# footprints tied to the gripper (stbphd_cli/dynamics/fem.py). E and nu come from meat.
defaults:
  - /dynamics_fem_schema@_here_
  - _self_
name: fem
nodes: 9
claw_radius_cm: 3.0
claw_stiffness_n_m: 2.0e4
damping_ratio: 0.7
gravity: true
cache_dir: outputs/cache   # assembled stiffness, reused across trials and sweep jobs
