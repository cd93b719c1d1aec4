# @package _global_
# experiment=mismatch: one world knob on the ideal world (ft_latency_steps=1); docs/method.md §4a.
knob: ft_latency_steps=1
world:
  ft_latency_steps: 1
