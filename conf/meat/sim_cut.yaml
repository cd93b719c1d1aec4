# @package _global_
# The paper's simulation cut (Table 1): V = 0.03 m^3, rho0 = 975 kg/m^3 (M = 29.25 kg),
# E = 3 MPa, nu = 0.45, six claws, initial lift speed 2 cm/s; initial CoG of Table 3, track 3.
mass: null
meat:
  name: sim_cut
  mass: ${cut_mass:${mass}}
  volume: 0.03
  rho0: 975.0
  aspect: [1.0, 1.0, 1.0]
  shape: box
  density_amplitude: 0.04
  density_modes: 6
  composition: layered      # lean with a fat cap and a bone (docs/method.md §4): a real cut's contrast
  E: 3.0e6
  nu: 0.45
  claws: 6
  claw_angles_deg: null
  claw_jitter_deg: 12.0
  claw_height_frac: 0.6
  initial_cog_cm: [24.97, 20.01, 7.49]
  initial_speed_cm_s: 2.0
