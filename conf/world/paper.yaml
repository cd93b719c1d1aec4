# @package _global_
# The paper's world: a real cell, with the values of its datasheets (stbphd_cli/sim/world.py;
# each value and its source in docs/method.md §4a). Every knob can be set alone, e.g.
#   stbphd run world=paper world.ft_latency_ms=10   # a slower F/T link
#   stbphd run world.camera_sees=surface           # the ideal world with one knob on
world:
  name: paper
  substeps: null                # the truth on the F/T's own grid: tau * ft_rate_hz = 25 a step
  ft_rate_hz: 500               # a wrist F/T streams at 0.5-1 kHz (ATI Axia80 class)
  ft_cutoff_hz: 100             # its internal low-pass at a typical setting
  ft_latency_ms: 4              # sample to driver over the fieldbus: a few ms
  ft_decimate: mean             # the driver hands a step the mean of its samples
  ft_noise_spread: 0.2          # this unit's noise level within 20 % of the datasheet's
  ft_gain_error: 0.01           # 1 % calibration accuracy per axis
  ft_drift_n_sqrt_s: 0.01       # bias random walk after the tare (0.02 N over 5 s)
  gripper_mass_kg: 1.0          # a compliant six-claw gripper below the wrist F/T
  gripper_mass_tolerance: 0.01  # its mass known to 1 % for the gravity/inertia compensation
  mass_source: ft               # the cut weighed by the same F/T before the lift (its gain shared)
  mass_error: 0.005             # mass_source=scale: a checkweigher's class
  volume_error: 0.04            # mass_source=volume: rho0 x an RGB-D volume estimate
  weighing_s: 0.5               # the static weighing's duration
  camera_rate_hz: 30            # an RGB-D camera's frame rate
  camera_latency_ms: 50         # capture to the driver: exposure, transfer, segmentation
  camera_sees: surface          # the visible top surface, lowered by half the cut's height
  camera_dof: 4.0               # heavy-tailed segmentation errors (Student-t, covariance R)
  camera_noise_spread: 0.2      # this unit's noise level within 20 % of the datasheet's
  camera_noise_scale: 1.0
  detect_spread: 0.01           # this unit's p_D around the datasheet's
  occlusion_closing_s: 0.5      # the claws close over the first 0.5 s ...
  occlusion_tilt_deg: 10.0      # ... and occlude the cut when the gripper tilts beyond 10 deg
  occluded_detect_factor: 0.5   # p_detect halves while occluded
  prior_source: camera          # the filters start from the camera's first frame
sensor:
  force_std: 0.15               # N per raw F/T sample (0.1-0.2 N for this class)
  force_bias_std: 0.1           # N, the residual bias after the tare
