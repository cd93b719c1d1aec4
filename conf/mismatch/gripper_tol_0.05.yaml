# @package _global_
# experiment=mismatch: one world knob on the ideal world (gripper_mass_tolerance=0.05); docs/method.md §4a.
knob: gripper_mass_tolerance=0.05
world:
  gripper_mass_kg: 1.0
  gripper_mass_tolerance: 0.05
