# @package _global_
# experiment=mismatch: one world knob on the ideal world (ft_drift_n_sqrt_s=0.2); docs/method.md §4a.
knob: ft_drift_n_sqrt_s=0.2
world:
  ft_drift_n_sqrt_s: 0.2
