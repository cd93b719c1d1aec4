# @package _global_
# experiment=mismatch: 20 % of the CoG observations carry a 5 cm gross error; docs/method.md §4a.
knob: outlier_rate=0.2
sensor:
  outlier_rate: 0.2
