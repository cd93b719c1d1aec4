# Unscented Kalman filter (filterpy sigma points): a sanity baseline (equals kf on this linear model).
# Defaults come from the schema; `stbphd run filter=ukf --cfg job` shows them.
defaults:
  - /filter_ukf_schema@_here_
  - _self_
name: ukf
