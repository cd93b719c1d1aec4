# @package _global_
# Computation time for Table 5's Comp. Time column (STB-PHD against gamma): every method timed per trial (chunk=1:
# each trial is its own chunk, its filter loop timed alone), the jobs taking turns trial by
# trial in one process (hydra/launcher=interleaved, stbphd_cli/hydra_plugin/interleaved_launcher.py), so
# that a change of machine load falls on every arm of a trial alike; `repeat` independent
# runs of the whole, one after another. The claims use each trial's fastest of its runs,
# back to back (time_runs) and over the repeats (conf/claims.yaml); no time is a chunk's
# divided by its trial count. `stbphd reproduce` sets trials, repeats and seed.
#   stbphd run -m experiment=timing_table5 repeat=0,1,2
defaults:
  - override /hydra/launcher: interleaved
  - override /filter: stb_phd

tag: timing_table5
chunk: 1
time_runs: 3  # each trial's filter run 3 times back to back, its time the fastest
trials: 10
hydra:
  sweep:
    dir: outputs/reproduce/timing_table5
  sweeper:
    params:
      repeat: 0,1,2
      world: ideal,paper
      gamma: 0,0.3,0.5,0.7,1
