# @package _global_
# experiment=mismatch: a residual F/T bias of std 0.1 N; docs/method.md §4a.
knob: force_bias_std=0.1
sensor:
  force_bias_std: 0.1
