# @package _global_
# Table 4: every method on the same CoG trajectories (same seed, same trials), the paper's
# four baselines, the starting point, and our sanity baselines; open loop (tracking
# metrics) and with posture correction (TC Time, success); in the ideal and the paper
# world; each filter force-driven and kinematic, so the report has both the paper's setting
# (baselines kinematic, STB-PHD with its physics) and the fair one (everyone given the
# force). `stbphd reproduce` sets the trial count of its design (conf/claims.yaml).
#   stbphd run -m experiment=table4
tag: table4
trials: 20
hydra:
  sweep:
    dir: outputs/reproduce/table4
  sweeper:
    params:
      filter: stb_phd,lmb,tpmbm,phd_ha,smc_phd,starting_point,gm_phd,kf,ukf
      filter.prediction: force,kinematic
      world: ideal,paper
      controller: none,posture
