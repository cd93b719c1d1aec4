# @package _global_
# experiment=mismatch: Student-t camera errors with 2.5 degrees of freedom; docs/method.md §4a.
knob: camera_dof=2.5
world:
  camera_dof: 2.5
