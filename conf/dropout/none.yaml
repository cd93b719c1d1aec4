name: none
rate: 0.0
burst_len: 1.0
