# @package _global_
# experiment=mismatch: the filters' prior from the first camera frame, not the truth; docs/method.md §4a.
knob: prior_source=camera
world:
  prior_source: camera
