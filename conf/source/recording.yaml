# @package _global_
# Measurements from a recorded log instead of the simulator:
#   stbphd run source=recording recording.path=run3.csv mass=5.74
# Column schema and conventions: docs/recordings.md. One recording is one trial.
source:
  name: recording
trials: 1
recording:
  format: auto
