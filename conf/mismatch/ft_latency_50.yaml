# @package _global_
# experiment=mismatch: a 50 ms F/T latency on its 500 Hz stream; docs/method.md §4a.
knob: ft_latency_ms=50
world:
  ft_rate_hz: 500
  ft_latency_ms: 50.0
