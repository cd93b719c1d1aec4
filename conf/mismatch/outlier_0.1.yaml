# @package _global_
# experiment=mismatch: 10 % of the CoG observations carry a 5 cm gross error; docs/method.md §4a.
knob: outlier_rate=0.1
sensor:
  outlier_rate: 0.1
