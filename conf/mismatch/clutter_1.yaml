# @package _global_
# experiment=mismatch: 1 false CoG point(s) a step on average (the filters are told the rate); docs/method.md §4a.
knob: clutter_rate=1
sensor:
  clutter_rate: 1.0
