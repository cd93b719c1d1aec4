# @package _global_
# Table 3, the dynamics stability study (Section 4.3.1): the six volumes 0.02-0.045 m^3 with
# their initial CoG points, in both worlds (the paper: 50 runs). `stbphd reproduce` sets the
# trial count of its design (conf/claims.yaml).
#   stbphd run -m experiment=table3
tag: table3
trials: 8
hydra:
  sweep:
    dir: outputs/reproduce/table3
  sweeper:
    params:
      meat: sim_v020,sim_v025,sim_v030,sim_v035,sim_v040,sim_v045
      world: ideal,paper
