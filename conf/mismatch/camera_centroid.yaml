# @package _global_
# experiment=mismatch: the camera sees the geometric centroid, not the CoG; docs/method.md §4a.
knob: camera_sees=centroid
world:
  camera_sees: centroid
