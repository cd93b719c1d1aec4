"""Sweeps that lose nothing: skip complete jobs, report progress and failures.

Each job directory gets a `.stbphd_status` file (ran / skipped / failed, with the job's
overrides). A job whose two Parquet files exist and carry this job's config hash in their
metadata is complete and is skipped on a re-run of the same sweep (same overrides, same
`hydra.sweep.dir`) unless `force=true`. Temporary files of a job that died are removed when
it is re-run. The `SweepReport` Hydra callback prints the totals when the sweep ends.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from stbphd_cli.io import atomic_write_text, read_metadata

log = logging.getLogger("stbphd")
STATUS = ".stbphd_status"
OUTPUTS = ("trials.parquet", "summary.parquet")
# Keys that change how a job runs or reports, not what it computes.
NOT_HASHED = ("progress", "force", "fail_fast", "chunk", "time_limit_h")
TOTAL_ENV = "STBPHD_SWEEP_TOTAL"
FAILED: list[str] = []  # filled in the launching process by SweepReport


def job_hash(cfg: DictConfig) -> str:
    """sha256 (16 hex) of the resolved config without the NOT_HASHED keys."""
    data = OmegaConf.to_container(cfg, resolve=True)
    for k in NOT_HASHED:
        data.pop(k, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def is_complete(out_dir: Path, digest: str) -> bool:
    """Both Parquet files present, readable, and written for this config."""
    try:
        return all(
            read_metadata(out_dir / name).get("stbphd.config_hash") == digest for name in OUTPUTS
        )
    except Exception:  # missing, truncated or foreign files: not complete
        return False


def clean_temp(out_dir: Path) -> int:
    """Remove the temporary files a killed job left behind; returns how many."""
    n = 0
    for p in out_dir.glob(".*.tmp"):
        p.unlink(missing_ok=True)
        n += 1
    return n


def write_status(out_dir: Path, state: str, overrides: list[str], detail: str = "") -> None:
    atomic_write_text(
        out_dir / STATUS, json.dumps({"state": state, "overrides": overrides, "detail": detail})
    )


# status files read in this process: path -> ((inode, size, mtime), content). A status is
# replaced, never edited (atomic_write_text), so an unchanged stamp is an unchanged file:
# each job's progress line reads only what changed since the last job's (not every file
# of the sweep again: ~10 ms a job at 300 jobs).
_READ: dict[str, tuple[tuple[int, int, int], dict]] = {}


def read_statuses(sweep_dir: Path) -> list[dict]:
    """The status of every job of the sweep directory that has one, in directory order."""
    out = []
    for p in sorted(sweep_dir.glob(f"*/{STATUS}")):
        key = str(p)
        try:
            st = p.stat()
            stamp = (st.st_ino, st.st_size, st.st_mtime_ns)
            hit = _READ.get(key)
            if hit is None or hit[0] != stamp:
                hit = _READ[key] = (stamp, json.loads(p.read_text()))
            out.append(hit[1] | {"dir": str(p.parent)})
        except (OSError, json.JSONDecodeError):
            continue
    return out


def counts(statuses: list[dict]) -> dict[str, int]:
    c = {"ran": 0, "skipped": 0, "failed": 0}
    for s in statuses:
        c[s["state"]] = c.get(s["state"], 0) + 1
    return c


def progress_line(sweep_dir: Path, num: int, overrides: list[str]) -> str:
    total = os.environ.get(TOTAL_ENV, "?")
    c = counts(read_statuses(sweep_dir))
    return (
        f"[job {num + 1}/{total}] {' '.join(overrides) or '(defaults)'}  "
        f"(done {c['ran']}, skipped {c['skipped']}, failed {c['failed']})"
    )


class SweepReport(Callback):
    """Prints a table of the sweep's jobs (report.console.jobs_table), its totals and failed
    jobs at the end of a multirun."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from rich.console import Console

        from stbphd_cli.report.console import jobs_table

        statuses = read_statuses(Path(config.hydra.sweep.dir))
        if statuses:
            Console(stderr=True).print(jobs_table(statuses, str(config.hydra.sweep.dir)))
        c = counts(statuses)
        failed = [s for s in statuses if s["state"] == "failed"]
        FAILED[:] = [" ".join(s["overrides"]) for s in failed]
        log.info(
            "sweep %s: %d jobs: ran %d, skipped %d (already complete), failed %d",
            config.hydra.sweep.dir,
            len(statuses),
            c["ran"],
            c["skipped"],
            c["failed"],
        )
        for s in failed:
            log.error("failed job: %s: %s", " ".join(s["overrides"]), s["detail"])
