# @package _global_
# experiment=mismatch: the mass as density x an RGB-D volume estimate (4 % error); docs/method.md §4a.
knob: mass_source=volume
world:
  mass_source: volume
