# @package _global_
# experiment=mismatch: the camera at 30 Hz on its own phase (steps without a new frame have none); docs/method.md §4a.
knob: camera_rate_hz=30
world:
  camera_rate_hz: 30.0
