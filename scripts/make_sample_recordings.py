"""Make the sample recordings in data/recordings/ (SYNTHETIC: produced by the simulator).

    .venv/bin/python scripts/make_sample_recordings.py

Simulates one default trial (seed 0, no clutter), exports it with `stbphd export` to CSV,
Parquet and a ROS 2 bag (MCAP), and writes two variants of the CSV: without ground truth
(`synthetic_grasp_no_truth.csv`) and without the camera CoG, for the CoG from the wrench
(`synthetic_grasp_wrench_only.csv`). Needs the [ros] extra for the bag. And a multi-pose
static recording of a known load for `stbphd identify` (`synthetic_poses.csv`, its truth in
`synthetic_poses.truth.yaml`; make_poses).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from hydra import compose, initialize_config_dir

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs
from stbphd_cli.recordings.export import bag_overrides, export
from stbphd_cli.recordings.readers import COG, TRUE
from stbphd_cli.run import run_job

OUT = Path(__file__).resolve().parent.parent / "data" / "recordings"


POSES_TRUTH = {
    "mass_kg": 2.0,
    "cog_m": [0.01, -0.02, 0.08],
    "force_bias_n": [1.0, -2.0, 3.0],
    "torque_bias_nm": [0.1, 0.0, -0.05],
}


def make_poses(out: Path = OUT) -> None:
    """12 random wrist poses (seed 4) held 2 s each, 1 s turns between them, a biased
    sensor with noise (recordings/poses.py); the truth beside it."""
    import numpy as np
    import yaml

    from stbphd_cli.recordings.poses import pose_recording, random_quats

    t = POSES_TRUTH
    df = pose_recording(
        t["mass_kg"],
        np.array(t["cog_m"]),
        np.array(t["force_bias_n"]),
        np.array(t["torque_bias_nm"]),
        random_quats(12, np.random.default_rng(4)),
        np.random.default_rng(3),
    )
    df.to_csv(out / "synthetic_poses.csv", index=False, float_format="%.17g")
    (out / "synthetic_poses.truth.yaml").write_text(
        "# the load synthetic_poses.csv was made with (scripts/make_sample_recordings.py)\n"
        + yaml.safe_dump(t, sort_keys=False)
    )


def main(out: Path = OUT) -> None:
    register_configs()
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        cfg = compose(
            "config", overrides=["trials=1", "progress=false", "sensor.clutter_rate=0", "seed=0"]
        )
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        run_job(cfg, run_dir)
        csv = export(run_dir, 0, "csv", out / "synthetic_grasp.csv")
        export(run_dir, 0, "parquet", out / "synthetic_grasp.parquet")
        export(run_dir, 0, "rosbag", out / "synthetic_grasp_bag")
        (out / "synthetic_grasp_bag.overrides").write_text(
            " ".join(bag_overrides(run_dir, 0)) + "\n"
        )
    df = pd.read_csv(csv)
    df.drop(columns=TRUE).to_csv(
        out / "synthetic_grasp_no_truth.csv", index=False, float_format="%.17g"
    )
    df.drop(columns=COG).to_csv(
        out / "synthetic_grasp_wrench_only.csv", index=False, float_format="%.17g"
    )
    (out / "README.md").write_text(
        "# Sample recordings (SYNTHETIC)\n\n"
        "Made by `scripts/make_sample_recordings.py` from one simulated default trial (seed 0);\n"
        "not robot data. Schema: `docs/recordings.md`.\n\n"
        "- `synthetic_grasp.csv`, `.parquet`: F/T, gripper position, camera CoG, truth, prior.\n"
        "- `synthetic_grasp_bag/`: the same as a ROS 2 bag (MCAP); run it with the overrides in\n"
        "  `synthetic_grasp_bag.overrides` (a bag has no prior columns).\n"
        "- `synthetic_grasp_no_truth.csv`: without ground truth (truth metrics are n/a).\n"
        "- `synthetic_grasp_wrench_only.csv`: without the camera CoG: the CoG comes from the "
        "wrench\n"
        "  (use `recording.cog_along_force_cm=-3`, the cut's CoG is ~3 cm below the claws).\n"
        "- `synthetic_poses.csv`: a held load at 12 wrist poses (quaternions qx..qw, sensor-frame\n"
        "  wrench, a biased sensor; `static` marks the held samples) for `stbphd identify`;\n"
        "  the load it was made with in `synthetic_poses.truth.yaml`.\n"
    )
    make_poses(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
