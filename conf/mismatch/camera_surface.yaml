# @package _global_
# experiment=mismatch: the camera sees the visible top surface, lowered by half the height; docs/method.md §4a.
knob: camera_sees=surface
world:
  camera_sees: surface
