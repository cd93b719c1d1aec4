# @package _global_
# experiment=mismatch: two knobs at once on the ideal world: the cut's mass known to 1 % and a 0.5 N
# residual F/T bias (both enter the physics reference); docs/method.md §4a.
knob: mass_error=0.01+force_bias_std=0.5
world:
  mass_error: 0.01
sensor:
  force_bias_std: 0.5
