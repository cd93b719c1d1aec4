# @package _global_
# A pork cut of the paper's application tests (Tables 6-7): M = 5.25 kg, so V = M / rho0.
# Shape (a flat cut, 2:1.5:1) and CoG are ours: the paper gives only the mass.
mass: 5.25
meat:
  name: pork_5_25
  mass: ${cut_mass:${mass},5.25}
  volume: null
  rho0: 975.0
  aspect: [2.0, 1.5, 1.0]
  shape: box
  density_amplitude: 0.04
  density_modes: 6
  composition: layered
  E: 3.0e6
  nu: 0.45
  claws: 6
  claw_angles_deg: null
  claw_jitter_deg: 12.0
  claw_height_frac: 0.6
  initial_cog_cm: [25.0, 20.0, 5.0]
  initial_speed_cm_s: 2.0
