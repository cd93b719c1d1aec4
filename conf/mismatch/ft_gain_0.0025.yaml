# @package _global_
# experiment=mismatch: one world knob on the ideal world (ft_gain_error=0.0025); docs/method.md §4a.
knob: ft_gain_error=0.0025
world:
  ft_gain_error: 0.0025
