# @package _global_
# The paper's world: what a real cell has that the filters' model lacks (stbphd_cli/sim/world.py;
# each value and its reasoning in docs/method.md §4a). Every knob can be set alone, e.g.
#   stbphd run world=paper world.mass_error=0      # everything but the mass error
#   stbphd run world.ft_latency_steps=2            # the ideal world with one knob on
world:
  name: paper
  substeps: 10                  # truth on tau/10 = 5 ms: the force varies within a filter step
  gripper_mass_kg: 1.0          # a compliant six-claw gripper with its drives below the wrist F/T
  gripper_mass_tolerance: 0.01  # its mass known to 1 % for the gravity/inertia compensation
  ft_cutoff_hz: 5.0             # the sensor's own first-order low-pass
  ft_gain_error: 0.01           # 1 % per-axis calibration (gain) error
  ft_latency_steps: 1           # one 50 ms sample of F/T latency
  ft_drift_n_sqrt_s: 0.01       # bias random walk after the tare (0.02 N over 5 s)
  mass_error: 0.005             # the cut weighed to 0.5 % (a checkweigher's class)
  camera_centroid: true         # a depth camera sees the geometric centroid, not the CoG
  camera_dof: 4.0               # heavy-tailed segmentation errors (Student-t, covariance R)
  camera_latency_steps: 1       # 50 ms of depth processing
  occlusion_closing_s: 0.5      # the claws close over the first 0.5 s ...
  occlusion_tilt_deg: 10.0      # ... and occlude the cut when the gripper tilts beyond 10 deg
  occluded_detect_factor: 0.5   # p_detect halves while occluded
sensor:
  force_bias_std: 0.1           # N, residual per-trial bias after the tare
