# @package _global_
# experiment=mismatch: one world knob on the ideal world (mass_error=0.01); docs/method.md §4a.
knob: mass_error=0.01
world:
  mass_error: 0.01
