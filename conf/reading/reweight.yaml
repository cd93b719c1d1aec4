# @package _global_
# Reading: component weights scaled by their agreement with the reference when the KL test
# fires ("the probability in high-error regions is reduced"), so the cardinality can change.
filter:
  reweight: true
