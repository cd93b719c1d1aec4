# @package _global_
# experiment=mismatch: the claws occlude the cut (p_D halved) for the first 2 s; docs/method.md §4a.
knob: occlusion_closing_s=2
world:
  occlusion_closing_s: 2.0
  occluded_detect_factor: 0.5
