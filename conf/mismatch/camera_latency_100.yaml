# @package _global_
# experiment=mismatch: a 100 ms camera latency; docs/method.md §4a.
knob: camera_latency_ms=100
world:
  camera_latency_ms: 100.0
