# Kalman filter (filterpy) with the force as control input: a sanity baseline.
# Defaults come from the schema; `stbphd run filter=kf --cfg job` shows them.
defaults:
  - /filter_kf_schema@_here_
  - _self_
name: kf
