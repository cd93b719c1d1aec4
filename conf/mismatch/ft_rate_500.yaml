# @package _global_
# experiment=mismatch: the F/T streams at 500 Hz, the driver averages a step (noise at the raw rate); docs/method.md §4a.
knob: ft_rate_hz=500
world:
  ft_rate_hz: 500
