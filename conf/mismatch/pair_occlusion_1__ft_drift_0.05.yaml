# @package _global_
# experiment=mismatch: two knobs at once: the claws occlude the cut (p_D halved) for the first 1 s; and an F/T bias random walk of 0.05 N/sqrt(s); docs/method.md §4a.
knob: occlusion_closing_s=1+ft_drift_n_sqrt_s=0.05
world:
  occlusion_closing_s: 1.0
  occluded_detect_factor: 0.5
  ft_drift_n_sqrt_s: 0.05
