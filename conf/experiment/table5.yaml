# @package _global_
# Table 5: the error-compensation weight ablation (Section 4.3.3). Full count: trials=100.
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
      gamma: 0,0.3,0.5,0.7,1
