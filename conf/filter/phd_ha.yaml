# GM-PHD with Sage-Husa adaptation of the observation-noise covariance (PHD-HA family).
# Defaults not listed here come from the schema (stbphd_cli/filters/phd_ha.py and
# filters/common.py); `stbphd run filter=phd_ha --cfg job` shows them all.
defaults:
  - /filter_phd_ha_schema@_here_
  - _self_
name: phd_ha
p_detect: ${sensor.p_detect}
clutter_rate: ${sensor.clutter_rate}
workspace_cm: ${sensor.workspace_cm}
