# the load synthetic_poses.csv was made with (scripts/make_sample_recordings.py)
mass_kg: 2.0
cog_m:
- 0.01
- -0.02
- 0.08
force_bias_n:
- 1.0
- -2.0
- 3.0
torque_bias_nm:
- 0.1
- 0.0
- -0.05
