"""Behaviour kept bit for bit: the Parquet data of fixed runs equals the committed golden
copies (tests/golden/), timing columns aside. Written before the package's restructure
(issue 13) so that a refactor that changes a number fails here.

Exact on a CPU like the one that wrote the files (recorded in tests/golden/machine.json);
elsewhere to 1e-12 relative, because numpy's BLAS picks its kernels by CPU and small
matrix products may then differ in the last bit. Columns added later are allowed; every
golden column must still be there with the same values.

Regenerate (only when a change of numbers is intended and said so):
    STBPHD_WRITE_GOLDEN=1 .venv/bin/python -m pytest tests/test_golden.py
"""

import json
import os
import platform
from pathlib import Path

import pandas as pd
import pytest

from stbphd_cli.run import TIMING_COLUMNS, run_job

GOLDEN = Path(__file__).resolve().parent / "golden"
DATA = Path(__file__).resolve().parent.parent / "data" / "recordings"
RUNS = {
    "default": ["trials=3"],
    "fem": ["dynamics=fem", "trials=2"],
    "recording": ["source=recording", f"recording.path={DATA / 'synthetic_grasp.csv'}"],
    "posture": ["controller=posture", "trials=1"],
    **{
        f"filter_{f}": [f"filter={f}", "trials=1", "loss=0.1", "sensor.clutter_rate=0.5"]
        for f in (
            "gm_phd",
            "kf",
            "lmb",
            "phd_ha",
            "smc_phd",
            "starting_point",
            "stb_phd",
            "tpmbm",
            "ukf",
        )
    },
}
WRITE = os.environ.get("STBPHD_WRITE_GOLDEN") == "1"


def cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(
                (ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), ""
            )
    except OSError:
        return platform.processor()


def same_machine() -> bool:
    meta = json.loads((GOLDEN / "machine.json").read_text())
    return meta["cpu"] == cpu() and meta["machine"] == platform.machine()


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    df = df.drop(columns=[c for c in TIMING_COLUMNS if c in df])
    return df.drop(columns=[c for c in ("source",) if c in df])  # a path: differs per checkout


@pytest.mark.parametrize("name", sorted(RUNS))
def test_parquet_data_equals_the_golden_copy(make_cfg, tmp_path, name):
    cfg = make_cfg(*RUNS[name], "progress=false")
    run_job(cfg, tmp_path)
    for part in ("trials", "summary"):
        got = comparable(pd.read_parquet(tmp_path / f"{part}.parquet"))
        path = GOLDEN / f"{name}.{part}.parquet"
        if WRITE:
            GOLDEN.mkdir(exist_ok=True)
            got.to_parquet(path, index=False)
            (GOLDEN / "machine.json").write_text(
                json.dumps({"cpu": cpu(), "machine": platform.machine()}) + "\n"
            )
            continue
        want = pd.read_parquet(path)
        missing = set(want.columns) - set(got.columns)
        assert not missing, f"{name}.{part}: columns gone: {sorted(missing)}"
        got = got[list(want.columns)]
        if same_machine():
            pd.testing.assert_frame_equal(got, want, check_exact=True)
        else:
            pd.testing.assert_frame_equal(got, want, check_exact=False, rtol=1e-12, atol=1e-15)
