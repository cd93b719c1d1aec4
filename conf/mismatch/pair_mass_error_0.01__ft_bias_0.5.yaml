# @package _global_
# experiment=mismatch: two knobs at once: the mass from a checkweigher with a 1 % error; and a residual F/T bias of std 0.5 N; docs/method.md §4a.
knob: mass_source=scale+mass_error=0.01+force_bias_std=0.5
world:
  mass_source: scale
  mass_error: 0.01
sensor:
  force_bias_std: 0.5
