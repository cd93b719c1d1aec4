# @package _global_
# experiment=mismatch: one world knob on the ideal world (substeps=10); docs/method.md §4a.
knob: substeps=10
world:
  substeps: 10
