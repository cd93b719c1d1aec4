# @package _global_
# experiment=mismatch: the mass from a checkweigher with a 1 % error; docs/method.md §4a.
knob: mass_source=scale+mass_error=0.01
world:
  mass_source: scale
  mass_error: 0.01
