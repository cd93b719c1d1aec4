# The filter-model world: the truth is the filters' own model (every knob of
# stbphd_cli/sim/world.py off). A filter with the force input is optimal here by construction.
name: ideal
substeps: 1
gripper_mass_kg: 0.0
gripper_mass_tolerance: 0.0
ft_cutoff_hz: null
ft_gain_error: 0.0
ft_latency_steps: 0
ft_drift_n_sqrt_s: 0.0
mass_error: 0.0
camera_centroid: false
camera_dof: null
camera_latency_steps: 0
occlusion_closing_s: 0.0
occlusion_tilt_deg: 90.0
occluded_detect_factor: 1.0
