# @package _global_
# experiment=mismatch: two knobs at once on the ideal world: the claws occlude the cut for the first
# second while the F/T bias drifts; docs/method.md §4a.
knob: occlusion_closing_s=1+ft_drift_n_sqrt_s=0.05
world:
  occlusion_closing_s: 1.0
  occluded_detect_factor: 0.5
  ft_drift_n_sqrt_s: 0.05
