# @package _global_
# Reading: R_t in the likelihood and the pseudo-measurement correction.
filter:
  compensation: both
