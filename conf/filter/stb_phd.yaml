# STB-PHD (paper Section 3.2, Algorithm 1; our reading in docs/method.md).
# Defaults not listed here come from the schema (stbphd_cli/filters/stb_phd.py and
# filters/common.py); `stbphd run filter=stb_phd --cfg job` shows them all.
defaults:
  - /filter_stb_phd_schema@_here_
  - _self_
name: stb_phd
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
gamma: ${gamma}
