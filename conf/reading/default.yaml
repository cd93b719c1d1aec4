# @package _global_
# STB-PHD's default reading of Algorithm 1: force-driven prediction, reference from the
# prior, compensation as a gamma-weighted pseudo-measurement, weights unchanged (docs/method.md §5).
filter:
  prediction: force
  reference_init: prior
  compensation: pseudo_measurement
  reweight: false
