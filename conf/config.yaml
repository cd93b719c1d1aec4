# stbphd run: the primary config. Shorthands (loss, mass, gamma, seed, trials) are
# interpolated into the groups; override them on the command line, e.g.
#   stbphd run filter=stb_phd loss=0.15 mass=5.74
#   stbphd run -m loss=0.05,0.10,0.15 mass=5.25,5.42,5.74
defaults:
  - run_schema
  - _self_
  - meat: sim_cut
  - dynamics: point_mass
  - filter: stb_phd
  - dropout: bernoulli
  - sensor: ft_camera
  - world: ideal
  - source: simulator
  - controller: none
  - reading: null      # STB-PHD's readings of Algorithm 1 (conf/reading/; filter=stb_phd only)
  - mismatch: null     # one world knob for experiment=mismatch (conf/mismatch/)
  - experiment: null

loss: 0.05        # F/T data-loss rate, in [0, 1)
mass: null        # kg; null = from the meat preset (the preset sets it, or its volume does)
load: null        # a load file (stbphd identify --out): sets the mass; a recording also loses its F/T bias
gamma: 0.7        # STB-PHD error-compensation weight (Table 2)
seed: 0
trials: 20
tag: null         # which table a run belongs to (set by the experiment configs)
knob: null        # which world knob a run varies (set by conf/mismatch/ presets)
T: 5.0            # s, tracking duration (Table 2)
tau: 0.05         # s, sampling period (Table 2)
progress: true    # rich progress bar over trials
chunk: 1024       # trials a chunk (any chunk gives the same numbers; bounds the memory)
time_runs: 1      # the filter's runs a chunk, a trial's time its fastest (timing experiments: 3)
force: false      # re-run complete jobs; replace a run directory written by another config
time_limit_h: 24  # a job estimated (preflight.py) to take longer is refused; raise it to run
fail_fast: false  # multirun: stop at the first failed job (default: run the rest, report it)

gripper:
  lift_accel_cm_s2: 0.56          # with the 2 cm/s start: ~17 cm rise over 5 s (Table 3)
  waypoints_cm: [[0.0, 0.0], [0.4, 0.9], [-0.2, 1.8], [-0.6, 1.9]]

grasp:                            # slip and TC Time (docs/metrics.md)
  friction_mu: 0.08               # paper: 0.05-0.1
  claw_normal_force_n: 80.0
  moment_threshold_cm: 1.0        # stable: moment < M g x 1 cm ...
  speed_threshold_cm_s: 1.0       # ... and CoG speed relative to the gripper < 1 cm/s ...
  dwell_s: 0.5                    # ... for 0.5 s

metrics:
  ospa_c_cm: 5.0    # OSPA cut-off c; all *_pct metrics are percent of c
  ospa_p: 2.0
  atcd_window: 10   # steps (0.5 s at tau = 0.05 s)

hydra:
  run:   # the suffix: 6 random hex digits, so that runs started in the same second never share
    dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-${stbphd.unique:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-${stbphd.unique:}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    sweep_report:
      _target_: stbphd_cli.sweep.SweepReport
