# @package _global_
# experiment=mismatch: one world knob on the ideal world (force_bias_std=0.5); docs/method.md §4a.
knob: force_bias_std=0.5
sensor:
  force_bias_std: 0.5
