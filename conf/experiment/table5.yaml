# @package _global_
# Table 5: the error-compensation weight ablation (Section 4.3.3), in both worlds, with
# STB-PHD's default reading and our reading of the paper (conf/reading/). `stbphd reproduce`
# sets the trial count of its design (conf/claims.yaml).
#   stbphd run -m experiment=table5
defaults:
  - override /filter: stb_phd

tag: table5
trials: 20
hydra:
  sweep:
    dir: outputs/reproduce/table5
  sweeper:
    params:
      world: ideal,paper
      reading: default,paper
      gamma: 0,0.3,0.5,0.7,1
