# @package _global_
# Table 3 track: V = 0.035 m^3 (M = rho0 V), its initial CoG; otherwise the simulation cut of
# Table 1. Used by experiment=table3 (the dynamics stability study, Section 4.3.1).
defaults:
  - /meat/sim_cut@_here_
  - _self_
meat:
  name: sim_v035
  volume: 0.035
  initial_cog_cm: [24.99, 17.50, 10.01]
