# @package _global_
# experiment=mismatch: Student-t camera errors with 4 degrees of freedom; docs/method.md §4a.
knob: camera_dof=4
world:
  camera_dof: 4.0
