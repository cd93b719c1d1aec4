# @package _global_
# experiment=mismatch: one world knob on the ideal world (mass_error=0.0025); docs/method.md §4a.
knob: mass_error=0.0025
world:
  mass_error: 0.0025
