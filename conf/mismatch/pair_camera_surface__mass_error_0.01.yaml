# @package _global_
# experiment=mismatch: two knobs at once: the camera sees the visible top surface, lowered by half the height; and the mass from a checkweigher with a 1 % error; docs/method.md §4a.
knob: camera_sees=surface+mass_source=scale+mass_error=0.01
world:
  camera_sees: surface
  mass_source: scale
  mass_error: 0.01
