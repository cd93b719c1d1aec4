# @package _global_
# experiment=mismatch: one world knob on the ideal world (occlusion_closing_s=1); docs/method.md §4a.
knob: occlusion_closing_s=1
world:
  occlusion_closing_s: 1.0
  occluded_detect_factor: 0.5
