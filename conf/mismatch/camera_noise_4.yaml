# @package _global_
# experiment=mismatch: the camera 4x noisier than the filters are told; docs/method.md §4a.
knob: camera_noise_scale=4
world:
  camera_noise_scale: 4.0
