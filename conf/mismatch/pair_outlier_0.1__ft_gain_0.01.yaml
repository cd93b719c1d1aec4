# @package _global_
# experiment=mismatch: two knobs at once: 10 % of the CoG observations carry a 5 cm gross error; and a per-axis F/T gain error of std 1 %; docs/method.md §4a.
knob: outlier_rate=0.1+ft_gain_error=0.01
sensor:
  outlier_rate: 0.1
world:
  ft_gain_error: 0.01
