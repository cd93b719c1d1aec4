"""Make the sample recordings in data/recordings/ (SYNTHETIC: produced by the simulator).

    .venv/bin/python scripts/make_sample_recordings.py

Simulates one default trial (seed 0, no clutter), exports it with `stbphd export` to CSV,
Parquet and a ROS 2 bag (MCAP), and writes two variants of the CSV: without ground truth
(`synthetic_grasp_no_truth.csv`) and without the camera CoG, for the CoG from the wrench
(`synthetic_grasp_wrench_only.csv`). Needs the [ros] extra for the bag.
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
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
