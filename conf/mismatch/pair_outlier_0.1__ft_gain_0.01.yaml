# @package _global_
# experiment=mismatch: two knobs at once on the ideal world: 10 % gross camera errors and a 1 % F/T
# gain error; docs/method.md §4a.
knob: outlier_rate=0.1+ft_gain_error=0.01
world:
  ft_gain_error: 0.01
sensor:
  outlier_rate: 0.1
