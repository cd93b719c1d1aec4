# @package _global_
# experiment=mismatch: two knobs at once on the ideal world: the camera sees the geometric centroid
# and the mass is known to 1 %; docs/method.md §4a.
knob: camera_centroid=true+mass_error=0.01
world:
  camera_centroid: true
  mass_error: 0.01
