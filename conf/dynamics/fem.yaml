# Linear-elastic FEM body (scikit-fem hexahedra; E and nu from meat), claws as physical
# footprints tied to the gripper (stbphd_cli/dynamics/fem.py).
#   mode=full: implicit solve of every dof (the reference; takes the posture tilt)
#   mode=reduced: fixed-claw modes + static correction (fast sweeps; 31^3 with CHOLMOD)
defaults:
  - /dynamics_fem_schema@_here_
  - _self_
name: fem
mode: full
modes: 10
basis: ritz               # reduced model's reference basis: ritz (2 x modes load-dependent Ritz vectors, fast) or eigen (exact modes, Lanczos)
nodes: 9                  # per side of the bounding box; the paper's body: 31
element_size_cm: null     # or a fixed voxel size: the element count then grows with volume
claw_radius_cm: 3.0
claw_stiffness_n_m: 2.0e4
damping_ratio: 0.7
gravity: true
cache_dir: outputs/cache  # assembled stiffness and reference modes, reused across trials and jobs
