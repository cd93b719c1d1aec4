# @package _global_
# experiment=mismatch: one world knob on the ideal world (mass_error=0.005); docs/method.md §4a.
knob: mass_error=0.005
world:
  mass_error: 0.005
