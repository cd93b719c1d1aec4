# @package _global_
# experiment=mismatch: one world knob on the ideal world (ft_cutoff_hz=5); docs/method.md §4a.
knob: ft_cutoff_hz=5
world:
  ft_cutoff_hz: 5.0
