# @package _global_
# experiment=mismatch: one world knob on the ideal world (camera_dof=10); docs/method.md §4a.
knob: camera_dof=10
world:
  camera_dof: 10.0
