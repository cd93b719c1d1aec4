# @package _global_
# Reading: R_t replaces R in the update's likelihood (Section 4.1), no pseudo-measurement.
filter:
  compensation: likelihood
