# @package _global_
# experiment=mismatch: one sensor knob on the ideal world (outlier_rate=0.2): 20 % of the CoG
# observations carry a 5 cm gross error the filters' Gaussian model does not expect; docs/method.md
# §4a.
knob: outlier_rate=0.2
sensor:
  outlier_rate: 0.2
