# @package _global_
# experiment=mismatch: a 200 ms camera latency; docs/method.md §4a.
knob: camera_latency_ms=200
world:
  camera_latency_ms: 200.0
