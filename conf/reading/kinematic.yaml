# @package _global_
# Reading: the GM-PHD predicts with constant velocity; the physics enters only through the
# reference (Algorithm 1, line 8 never says the prediction uses the force).
filter:
  prediction: kinematic
