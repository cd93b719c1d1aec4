# @package _global_
# experiment=mismatch: one sensor knob on the ideal world (clutter_rate=5): five false CoG points
# per step on average, uniform over the workspace (the filters are told the rate); docs/method.md
# §4a.
knob: clutter_rate=5
sensor:
  clutter_rate: 5.0
