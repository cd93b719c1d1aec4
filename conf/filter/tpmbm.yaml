# Trajectory PMBM filter (Garcia-Fernandez et al. 2020), L-scan window of 5 states.
# Defaults not listed here come from the schema (stbphd_cli/filters/tpmbm.py and
# filters/common.py); `stbphd run filter=tpmbm --cfg job` shows them all.
defaults:
  - /filter_tpmbm_schema@_here_
  - _self_
name: tpmbm
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
