# @package _global_
# experiment=mismatch: the F/T's internal low-pass at 5 Hz; docs/method.md §4a.
knob: ft_cutoff_hz=5
world:
  ft_cutoff_hz: 5.0
