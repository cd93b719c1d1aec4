# The physics-only prediction from the starting point (paper Figure 4): dead reckoning.
# Defaults come from the schema; `stbphd run filter=starting_point --cfg job` shows them.
defaults:
  - /filter_starting_point_schema@_here_
  - _self_
name: starting_point
