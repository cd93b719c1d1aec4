# @package _global_
# Reading: the reference starts from the initial state the task gives (Table 1's 2 cm/s,
# Table 3's initial CoG), not from the filter's prior.
filter:
  reference_init: known
