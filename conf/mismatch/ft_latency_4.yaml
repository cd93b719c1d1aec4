# @package _global_
# experiment=mismatch: a 4 ms F/T latency on its 500 Hz stream; docs/method.md §4a.
knob: ft_latency_ms=4
world:
  ft_rate_hz: 500
  ft_latency_ms: 4.0
