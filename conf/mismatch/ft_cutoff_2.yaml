# @package _global_
# experiment=mismatch: the F/T's internal low-pass at 2 Hz; docs/method.md §4a.
knob: ft_cutoff_hz=2
world:
  ft_cutoff_hz: 2.0
