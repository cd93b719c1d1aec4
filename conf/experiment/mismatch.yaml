# @package _global_
# Where does the physics-guided compensation help? Each world knob alone on the ideal world
# over a documented range (conf/mismatch/, docs/method.md §4a), the sensor's outliers and
# clutter, and five knob pairs; gamma in {0, 0.7 (the paper's), 1}, STB-PHD with today's
# reading and with our reading of the paper (conf/reading/paper.yaml). The report maps, per
# setting, the verdicts of gamma = 0.7 and 1 against gamma = 0 on OSPA and GOSPA with the track
# loss beside (conf/claims.yaml). 52 x 3 x 2 = 312 jobs.
#   stbphd run -m experiment=mismatch
defaults:
  - override /filter: stb_phd

tag: mismatch
trials: 30
hydra:
  sweep:
    dir: outputs/mismatch
  sweeper:
    params:
      mismatch: none,substeps_10,gripper_tol_0.01,gripper_tol_0.05,gripper_tol_0.1,ft_cutoff_10,ft_cutoff_5,ft_cutoff_2,ft_gain_0.0025,ft_gain_0.005,ft_gain_0.01,ft_gain_0.02,ft_rate_500,ft_latency_4,ft_latency_10,ft_latency_50,ft_drift_0.01,ft_drift_0.05,ft_drift_0.2,ft_bias_0.1,ft_bias_0.5,ft_bias_1,mass_error_0.0025,mass_error_0.005,mass_error_0.01,mass_error_0.02,mass_source_ft,mass_source_volume,camera_centroid,camera_surface,camera_dof_10,camera_dof_4,camera_dof_2.5,camera_noise_2,camera_noise_4,camera_rate_30,camera_latency_50,camera_latency_100,camera_latency_200,occlusion_0.5,occlusion_1,occlusion_2,prior_camera,outlier_0.1,outlier_0.2,clutter_1,clutter_5,pair_mass_error_0.01__ft_bias_0.5,pair_ft_latency_10__camera_dof_4,pair_occlusion_1__ft_drift_0.05,pair_camera_surface__mass_error_0.01,pair_outlier_0.1__ft_gain_0.01
      reading: default,paper
      gamma: 0,0.7,1
