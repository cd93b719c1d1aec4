# @package _global_
# experiment=mismatch: two knobs at once on the ideal world: two steps of F/T latency and Student-t
# (4 dof) camera errors; docs/method.md §4a.
knob: ft_latency_steps=2+camera_dof=4
world:
  ft_latency_steps: 2
  camera_dof: 4.0
