# Each F/T step lost independently with probability `rate` (= the `loss` shorthand).
name: bernoulli
rate: ${loss}
burst_len: 1.0
