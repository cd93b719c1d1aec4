# @package _global_
# experiment=mismatch: one world knob on the ideal world (camera_dof=2.5); docs/method.md §4a.
knob: camera_dof=2.5
world:
  camera_dof: 2.5
