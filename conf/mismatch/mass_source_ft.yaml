# @package _global_
# experiment=mismatch: the mass weighed by the same F/T before the lift (no gain error: exact here); docs/method.md §4a.
knob: mass_source=ft
world:
  mass_source: ft
