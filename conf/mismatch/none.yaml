# @package _global_
# experiment=mismatch: no knob: the ideal world itself; docs/method.md §4a.
knob: none
