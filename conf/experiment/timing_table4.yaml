# @package _global_
# Computation time for Table 4's Comp. Time column: every method timed per trial (chunk=1: each trial
# is its own chunk, its filter loop timed alone) in `repeat` independent runs of the same
# job, the repeats outermost so that a change of machine load falls on every method alike.
# The claims use each trial's fastest of its runs, back to back (time_runs) and over the
# repeats (conf/claims.yaml); no time is a
# chunk's divided by its trial count. `stbphd reproduce` sets trials, repeats and seed and
# runs these jobs one at a time whatever --jobs says.
#   stbphd run -m experiment=timing_table4 repeat=0,1,2
tag: timing_table4
chunk: 1
time_runs: 3  # each trial's filter run 3 times back to back, its time the fastest
trials: 10
hydra:
  sweep:
    dir: outputs/reproduce/timing_table4
  sweeper:
    params:
      repeat: 0,1,2
      world: ideal,paper
      filter: stb_phd,lmb,tpmbm,phd_ha,smc_phd
      filter.prediction: force,kinematic
