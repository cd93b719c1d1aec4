"""Make the sample recordings in data/recordings/ (SYNTHETIC: produced by the simulator),
shipped in the package and written by `stbphd samples --out DIR`.

    .venv/bin/python scripts/make_sample_recordings.py

Simulates one default trial (seed 0, no clutter), exports it with `stbphd export` to CSV,
Parquet and a ROS 2 bag (MCAP), and writes two variants of the CSV: without ground truth
(`synthetic_grasp_no_truth.csv`) and without the camera CoG, for the CoG from the wrench
(`synthetic_grasp_wrench_only.csv`). Needs the [ros] extra for the bag. And a multi-pose
static recording of the same cut held by the same F/T sensor (`synthetic_poses.csv`, its
truth in `synthetic_poses.truth.yaml`; make_poses) for `stbphd identify`, and the load
identified from it (`load.yaml`, as `stbphd identify --out` writes it), which fits the grasp:
`stbphd run source=recording recording.path=synthetic_grasp.csv load=load.yaml`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.commands.export import export_run
from stbphd_cli.config import register_configs
from stbphd_cli.recordings.export import bag_overrides
from stbphd_cli.recordings.readers import COG, TRUE
from stbphd_cli.run import run_job

OUT = Path(__file__).resolve().parent.parent / "data" / "recordings"


def grasp_load(run_dir: Path, cfg) -> dict:
    """The load of the simulated grasp: the cut's mass, its CoG from the gripper (= sensor,
    whose axes are the world's) at the first step, rounded to 0.1 mm, and the sensor's
    biases (none: the default sensor's force_bias_std is 0)."""
    steps = pd.read_parquet(run_dir / "trials.parquet")
    mass = float(pd.read_parquet(run_dir / "summary.parquet")["mass_kg"].iloc[0])
    first = steps.sort_values("step").iloc[0]
    cog = [round(float(first[f"true_{a}_m"] - first[f"grip_{a}_m"]), 4) for a in "xyz"]
    return {
        "mass_kg": mass,
        "cog_m": cog,
        "force_bias_n": [0.0, 0.0, 0.0],
        "torque_bias_nm": [0.0, 0.0, 0.0],
    }


def make_poses(truth: dict, cfg, out: Path = OUT) -> None:
    """12 random wrist poses (seed 4) held 2 s each, 1 s turns between them, the load
    `truth` read by the grasp's F/T sensor (its noise, cfg.sensor; recordings/poses.py);
    the truth beside it; and load.yaml: the load identified from it."""
    import numpy as np
    import yaml

    from stbphd_cli.identify import identify_recording, recording_params
    from stbphd_cli.io import atomic_write_text
    from stbphd_cli.recordings.poses import pose_recording, random_quats

    t = truth
    df = pose_recording(
        t["mass_kg"],
        np.array(t["cog_m"]),
        np.array(t["force_bias_n"]),
        np.array(t["torque_bias_nm"]),
        random_quats(12, np.random.default_rng(4)),
        np.random.default_rng(3),
        force_std=float(cfg.sensor.force_std),
        torque_std=float(cfg.sensor.torque_std),
    )
    df.to_csv(out / "synthetic_poses.csv", index=False, float_format="%.17g")
    (out / "synthetic_poses.truth.yaml").write_text(
        "# the load synthetic_poses.csv was made with: the cut of synthetic_grasp.csv, held by\n"
        "# the same (unbiased) F/T sensor (scripts/make_sample_recordings.py)\n"
        + yaml.safe_dump(t, sort_keys=False)
    )
    est = identify_recording(recording_params(str(out / "synthetic_poses.csv"), []))
    atomic_write_text(out / "load.yaml", yaml.safe_dump(est.as_dict(), sort_keys=False))


README = """# Sample recordings (SYNTHETIC)

Made by `scripts/make_sample_recordings.py` from one simulated default trial (seed 0);
not robot data. Schema: `docs/recordings.md`. `stbphd samples --out DIR` writes them.

- `synthetic_grasp.csv`, `.parquet`: F/T, gripper position, camera CoG, truth, prior.
- `synthetic_grasp_bag/`: the same as a ROS 2 bag (MCAP), with the run's outputs (estimate,
  reference, gripper pose and TF, KL; docs/recordings.md "Export and view"); run it with the
  overrides in `synthetic_grasp_bag.overrides` (a bag has no prior columns).
- `synthetic_grasp_no_truth.csv`: without ground truth (truth metrics are n/a).
- `synthetic_grasp_wrench_only.csv`: without the camera CoG: the CoG comes from the wrench
  (use `recording.cog_along_force_cm=-3`, the cut's CoG is ~3 cm below the claws).
- `synthetic_poses.csv`: the same cut held at 12 wrist poses by the same F/T sensor
  (quaternions qx..qw, sensor-frame wrench; `static` marks the held samples) for
  `stbphd identify`; the load it was made with in `synthetic_poses.truth.yaml`.
- `load.yaml`: the load `stbphd identify synthetic_poses.csv --out load.yaml` finds; it fits
  the grasp: `stbphd run source=recording recording.path=synthetic_grasp.csv load=load.yaml`.
"""


def main(out: Path = OUT) -> None:
    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose(
            "config", overrides=["trials=1", "progress=false", "sensor.clutter_rate=0", "seed=0"]
        )
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        run_job(cfg, run_dir)
        csv = export_run(run_dir, 0, "csv", out / "synthetic_grasp.csv", force=True)
        export_run(run_dir, 0, "parquet", out / "synthetic_grasp.parquet", force=True)
        export_run(run_dir, 0, "rosbag", out / "synthetic_grasp_bag", force=True)
        (out / "synthetic_grasp_bag.overrides").write_text(
            " ".join(bag_overrides(run_dir, 0)) + "\n"
        )
        truth = grasp_load(run_dir, cfg)
    df = pd.read_csv(csv)
    df.drop(columns=TRUE).to_csv(
        out / "synthetic_grasp_no_truth.csv", index=False, float_format="%.17g"
    )
    df.drop(columns=COG).to_csv(
        out / "synthetic_grasp_wrench_only.csv", index=False, float_format="%.17g"
    )
    (out / "README.md").write_text(README)
    make_poses(truth, cfg, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
