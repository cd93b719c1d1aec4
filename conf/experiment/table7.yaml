# @package _global_
# Tables 6-7: the application-test grid, mass {5.25, 5.42, 5.74} kg x F/T loss {5, 10, 15} %,
# on the pork-cut preset resized to each mass; open loop and with posture correction; in both
# worlds. `stbphd reproduce` sets the trial count of its design (conf/claims.yaml).
#   stbphd run -m experiment=table7
defaults:
  - override /meat: pork_5_25

tag: table7
trials: 10
hydra:
  sweep:
    dir: outputs/reproduce/table7
  sweeper:
    params:
      mass: 5.25,5.42,5.74
      loss: 0.05,0.10,0.15
      controller: none,posture
      world: ideal,paper
