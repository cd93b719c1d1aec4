# @package _global_
# experiment=mismatch: one world knob on the ideal world (camera_centroid=true); docs/method.md §4a.
knob: camera_centroid=true
world:
  camera_centroid: true
