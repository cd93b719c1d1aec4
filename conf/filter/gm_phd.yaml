# Plain GM-PHD (Vo & Ma 2006) with the force as control input: STB-PHD without the
# physics reference and the compensation.
# Defaults not listed here come from the schema (stbphd_cli/filters/gm_phd.py and
# filters/common.py); `stbphd run filter=gm_phd --cfg job` shows them all.
defaults:
  - /filter_gm_phd_schema@_here_
  - _self_
name: gm_phd
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
