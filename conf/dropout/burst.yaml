# Gilbert-Elliott bursts: long-run loss `rate` (= `loss`), mean burst length in steps.
name: burst
rate: ${loss}
burst_len: 4.0
