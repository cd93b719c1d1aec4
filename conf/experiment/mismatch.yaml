# @package _global_
# Where does the physics-guided compensation help? Each world knob alone on the ideal world
# over a documented range (conf/mismatch/, docs/method.md §4a), gamma in {0, 0.3, 0.5, 0.7, 1},
# STB-PHD with today's reading and with our reading of the paper (conf/reading/paper.yaml).
# The report draws OSPA and d-bar against gamma per knob and lists the knob values where some
# gamma > 0 beats gamma = 0 significantly (paired). 35 x 5 x 2 = 350 jobs.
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
      mismatch: none,substeps_10,gripper_tol_0.01,gripper_tol_0.05,gripper_tol_0.1,ft_cutoff_10,ft_cutoff_5,ft_cutoff_2,ft_gain_0.0025,ft_gain_0.005,ft_gain_0.01,ft_gain_0.02,ft_latency_1,ft_latency_2,ft_latency_4,ft_drift_0.01,ft_drift_0.05,ft_drift_0.2,ft_bias_0.1,ft_bias_0.5,ft_bias_1,mass_error_0.0025,mass_error_0.005,mass_error_0.01,mass_error_0.02,camera_centroid,camera_dof_10,camera_dof_4,camera_dof_2.5,camera_latency_1,camera_latency_2,camera_latency_4,occlusion_0.5,occlusion_1,occlusion_2
      reading: default,paper
      gamma: 0,0.3,0.5,0.7,1
