# Particle (SMC) PHD filter (Vo, Singh & Doucet 2005), the DOA-AVS family.
# Defaults not listed here come from the schema (stbphd_cli/filters/smc_phd.py and
# filters/common.py); `stbphd run filter=smc_phd --cfg job` shows them all.
defaults:
  - /filter_smc_phd_schema@_here_
  - _self_
name: smc_phd
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
