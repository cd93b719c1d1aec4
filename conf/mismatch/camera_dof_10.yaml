# @package _global_
# experiment=mismatch: Student-t camera errors with 10 degrees of freedom; docs/method.md §4a.
knob: camera_dof=10
world:
  camera_dof: 10.0
