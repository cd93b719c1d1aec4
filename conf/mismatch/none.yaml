# @package _global_
# experiment=mismatch: one world knob on the ideal world (none); docs/method.md §4a.
knob: none
