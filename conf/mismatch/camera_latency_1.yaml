# @package _global_
# experiment=mismatch: one world knob on the ideal world (camera_latency_steps=1); docs/method.md §4a.
knob: camera_latency_steps=1
world:
  camera_latency_steps: 1
