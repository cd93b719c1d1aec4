# @package _global_
# Our closest reading of the paper's text taken together (docs/method.md §5a): the reference
# from the given initial state (Algorithm 1 line 4, Tables 1 and 3), R_t in the likelihood
# (Section 4.1) as well as the posterior correction (line 19), and the weights of
# high-error components reduced (Section 3.2); the prediction uses the force (Algorithm 1's
# "Require: real-time gripper force (control input)").
filter:
  prediction: force
  reference_init: known
  compensation: both
  reweight: true
