# @package _global_
# Table 4: every method on the same CoG trajectories (same seed, same trials), the paper's
# four baselines, the starting point, and our sanity baselines; open loop (tracking
# metrics) and with posture correction (TC Time, success). Full count: trials=100.
#   stbphd run -m experiment=table4
tag: table4
trials: 20
hydra:
  sweep:
    dir: outputs/reproduce/table4
  sweeper:
    params:
      filter: stb_phd,lmb,tpmbm,phd_ha,smc_phd,starting_point,gm_phd,kf,ukf
      controller: none,posture
