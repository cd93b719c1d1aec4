# @package _global_
# Table 3 track: V = 0.02 m^3 (M = rho0 V), its initial CoG; otherwise the simulation cut of
# Table 1. Used by experiment=table3 (the dynamics stability study, Section 4.3.1).
defaults:
  - /meat/sim_cut@_here_
  - _self_
meat:
  name: sim_v020
  volume: 0.02
  initial_cog_cm: [15.01, 14.99, 9.98]
