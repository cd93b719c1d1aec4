# STB-PHD (paper Section 3.2, Algorithm 1; our reading in docs/method.md).
defaults:
  - /filter_stb_phd_schema@_here_
  - _self_
name: stb_phd
gamma: ${gamma}
kl_threshold: 6.0
window: 10
reference: dead_reckoning
cov_floor_cm2: 1.0e-3
p_survival: 1.0
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
accel_std: 0.01
missing_accel_std: 0.05
init_pos_std_cm: 0.5
init_vel_std_cm_s: 0.5
birth_weight: 1.0e-3
birth_pos_std_cm: 5.0
birth_vel_std_cm_s: 5.0
prune_threshold: 1.0e-5
merge_threshold: 4.0
max_components: 30
extract_threshold: 0.5
