# @package _global_
# experiment=mismatch: two knobs at once: a 10 ms F/T latency on its 500 Hz stream; and Student-t camera errors with 4 degrees of freedom; docs/method.md §4a.
knob: ft_latency_ms=10+camera_dof=4
world:
  ft_rate_hz: 500
  ft_latency_ms: 10.0
  camera_dof: 4.0
