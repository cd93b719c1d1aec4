# Labeled multi-Bernoulli filter (Reuter et al. 2014), the MGSTM-LMB family. For
# heavy-tailed noise: noise_scales: [1.0, 10.0], noise_weights: [0.9, 0.1].
# Defaults not listed here come from the schema (stbphd_cli/filters/lmb.py and
# filters/common.py); `stbphd run filter=lmb --cfg job` shows them all.
defaults:
  - /filter_lmb_schema@_here_
  - _self_
name: lmb
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
