# @package _global_
# experiment=mismatch: a 1 kg gripper below the F/T, its mass known to 1 %; docs/method.md §4a.
knob: gripper_mass_tolerance=0.01
world:
  gripper_mass_kg: 1.0
  gripper_mass_tolerance: 0.01
