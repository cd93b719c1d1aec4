# @package _global_
# experiment=mismatch: a 50 ms camera latency; docs/method.md §4a.
knob: camera_latency_ms=50
world:
  camera_latency_ms: 50.0
