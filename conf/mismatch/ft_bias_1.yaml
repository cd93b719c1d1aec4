# @package _global_
# experiment=mismatch: one world knob on the ideal world (force_bias_std=1); docs/method.md §4a.
knob: force_bias_std=1
sensor:
  force_bias_std: 1.0
