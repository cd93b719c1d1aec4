# Point-mass CoG dynamics (paper Section 3.1): M r'' = F_grasp + M g with compliant claws
# following the gripper plan and a smooth seeded asymmetric disturbance force.
defaults:
  - /dynamics_point_mass_schema@_here_
  - _self_
name: point_mass
grip_freq_hz: 1.5
grip_damping_ratio: 0.7
disturbance_rel: 0.01
disturbance_freq_hz: [0.1, 0.6]
disturbance_modes: 3
disturbance_vertical: 0.3
