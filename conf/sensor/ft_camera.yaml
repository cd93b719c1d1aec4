# Six-axis F/T sensor and a CoG observation, both every tau. R = diag(obs_var_cm2) is the
# paper's "R = [3, 3, 1]" (Table 2) read as variances in cm^2 (see docs/method.md).
name: ft_camera
force_std: 0.2
force_bias_std: 0.0
torque_std: 0.01
obs_var_cm2: [3.0, 3.0, 1.0]
outlier_rate: 0.0
outlier_std_cm: 5.0
p_detect: 0.98
clutter_rate: 0.0
workspace_cm: [0.0, 50.0, 0.0, 50.0, 0.0, 50.0]
