# @package _global_
# experiment=mismatch: one world knob on the ideal world (ft_cutoff_hz=2); docs/method.md §4a.
knob: ft_cutoff_hz=2
world:
  ft_cutoff_hz: 2.0
