# the load synthetic_poses.csv was made with: the cut of synthetic_grasp.csv, held by
# the same (unbiased) F/T sensor (scripts/make_sample_recordings.py)
mass_kg: 29.25
cog_m:
- 0.0009
- -0.0063
- -0.0373
force_bias_n:
- 0.0
- 0.0
- 0.0
torque_bias_nm:
- 0.0
- 0.0
- 0.0
