# Posture correction from the filter's CoG estimate (stbphd_cli/sim/controller.py): tilt the
# gripper to bring the CoG under the grasp centre, within actuator limits.
name: posture
gain_per_s: 1.0
max_tilt_rate_deg_s: 20.0
max_tilt_deg: 30.0
min_lever_cm: 1.0
