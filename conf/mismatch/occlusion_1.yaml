# @package _global_
# experiment=mismatch: the claws occlude the cut (p_D halved) for the first 1 s; docs/method.md §4a.
knob: occlusion_closing_s=1
world:
  occlusion_closing_s: 1.0
  occluded_detect_factor: 0.5
