# @package _global_
# experiment=mismatch: a per-axis F/T gain error of std 0.25 %; docs/method.md §4a.
knob: ft_gain_error=0.0025
world:
  ft_gain_error: 0.0025
