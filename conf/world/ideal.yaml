# The filter-model world: the truth is the filters' own model (every knob of
# stbphd_cli/sim/world.py off): an F/T sample and a camera frame per filter step, the F/T
# sensor measuring the claw force, the camera the CoG, the mass known, the prior as good as it
# says. A filter with the force input is optimal here by construction.
name: ideal
substeps: null
ft_rate_hz: null
ft_cutoff_hz: null
ft_latency_ms: 0.0
ft_decimate: mean
ft_noise_spread: 0.0
ft_gain_error: 0.0
ft_drift_n_sqrt_s: 0.0
gripper_mass_kg: 0.0
gripper_mass_tolerance: 0.0
mass_source: given
mass_error: 0.0
volume_error: 0.04
weighing_s: 0.5
camera_rate_hz: null
camera_latency_ms: 0.0
camera_sees: cog
camera_dof: null
camera_noise_spread: 0.0
camera_noise_scale: 1.0
detect_spread: 0.0
occlusion_closing_s: 0.0
occlusion_tilt_deg: 90.0
occluded_detect_factor: 1.0
prior_source: truth
