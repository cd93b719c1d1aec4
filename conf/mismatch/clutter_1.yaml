# @package _global_
# experiment=mismatch: one sensor knob on the ideal world (clutter_rate=1): one false CoG point per
# step on average, uniform over the workspace (the filters are told the rate); docs/method.md §4a.
knob: clutter_rate=1
sensor:
  clutter_rate: 1.0
