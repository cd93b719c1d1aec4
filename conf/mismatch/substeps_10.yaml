# @package _global_
# experiment=mismatch: the truth on a 10x finer grid than the filter step; docs/method.md §4a.
knob: substeps=10
world:
  substeps: 10
