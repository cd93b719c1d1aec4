# @package _global_
# experiment=mismatch: an F/T bias random walk of 0.01 N/sqrt(s); docs/method.md §4a.
knob: ft_drift_n_sqrt_s=0.01
world:
  ft_drift_n_sqrt_s: 0.01
