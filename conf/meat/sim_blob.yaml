# @package _global_
# An irregular cut: a seeded smooth blob of the simulation cut's volume (V = 0.03 m^3),
# voxelised by the deformable backends; claws where their rays leave its surface.
defaults:
  - /meat/sim_cut@_here_
  - _self_
meat:
  name: sim_blob
  shape: blob
  blob_roughness: 0.15
  blob_modes: 4
