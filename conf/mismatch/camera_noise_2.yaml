# @package _global_
# experiment=mismatch: the camera 2x noisier than the filters are told; docs/method.md §4a.
knob: camera_noise_scale=2
world:
  camera_noise_scale: 2.0
