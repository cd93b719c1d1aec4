# @package _global_
# Table 3, the dynamics stability study (Section 4.3.1): the six volumes 0.02-0.045 m^3 with
# their initial CoG points; 6 x 8 = 48 runs (the paper: 50). Full count: trials=9 (54).
#   stbphd run -m experiment=table3
tag: table3
trials: 8
hydra:
  sweep:
    dir: outputs/reproduce/table3
  sweeper:
    params:
      meat: sim_v020,sim_v025,sim_v030,sim_v035,sim_v040,sim_v045
