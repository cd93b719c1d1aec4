# @package _global_
# Computation time for Table 7's Comp. Time column (STB-PHD over mass x loss): every method timed per trial (chunk=1:
# each trial is its own chunk, its filter loop timed alone), the jobs taking turns trial by
# trial in one process (hydra/launcher=interleaved, stbphd_cli/hydra_plugin/interleaved_launcher.py), so
# that a change of machine load falls on every arm of a trial alike; `repeat` independent
# runs of the whole, one after another. The claims use each trial's fastest of its runs,
# back to back (time_runs) and over the repeats (conf/claims.yaml); no time is a chunk's
# divided by its trial count. `stbphd reproduce` sets trials, repeats and seed.
#   stbphd run -m experiment=timing_table7 repeat=0,1,2
defaults:
  - override /hydra/launcher: interleaved
  - override /meat: pork_5_25

tag: timing_table7
chunk: 1
time_runs: 3  # each trial's filter run 3 times back to back, its time the fastest
trials: 10
hydra:
  sweep:
    dir: outputs/reproduce/timing_table7
  sweeper:
    params:
      repeat: 0,1,2
      world: ideal,paper
      mass: 5.25,5.42,5.74
      loss: 0.05,0.10,0.15
