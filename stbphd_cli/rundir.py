"""What a run may do to its directory: nothing deleted or replaced that the user did not ask
for, and nothing half-written left behind.

- A run directory holding a run of another config (its Parquet files carry another config
  hash, sweep.job_hash) is not replaced unless `force=true`; the same config, complete, is
  not re-run (the sweeps' rule), incomplete, it resumes.
- A sweep directory holding jobs of another sweep (a job whose hash is none of this sweep's)
  is refused the same way.
- A run that fails removes what it created: the run directory if it made it (`.hydra/`,
  the log, temporary files), else the entries it added, and the parents it made if empty.
- A write that fails for lack of space or permission is said in one line naming the path
  and the reason.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from omegaconf import DictConfig, open_dict

from stbphd_cli import sweep
from stbphd_cli.io import read_metadata, write_failure  # noqa: F401 (re-exported)

PATH_KEYS = ("recording.path", "load")  # files a config names, relative to where it ran


def absolute_paths(cfg: DictConfig, cwd: str) -> DictConfig:
    """The config's file paths (PATH_KEYS) made absolute against `cwd`, in place: with
    hydra.job.chdir=true the job runs in its output directory, where a path relative to
    the directory the user ran in names nothing."""
    from omegaconf import OmegaConf

    for key in PATH_KEYS:
        value = OmegaConf.select(cfg, key)
        if value and not os.path.isabs(str(value)):
            OmegaConf.update(cfg, key, os.path.join(cwd, str(value)))
    return cfg


def task_hash(cfg: DictConfig, chdir: bool | None = None) -> str:
    """The config hash the job will write (run.task: Hydra's node removed, the paths made
    absolute under hydra.job.chdir, the load file applied), from a config composed with or
    without the hydra node (then `chdir` says hydra.job.chdir)."""
    from stbphd_cli.load_file import apply_load

    task = cfg.copy()
    if "hydra" in task:
        chdir = bool(task.hydra.job.chdir) if chdir is None else chdir
        with open_dict(task):
            del task["hydra"]
    if chdir:
        absolute_paths(task, os.getcwd())
    return sweep.job_hash(apply_load(task))


def stored_hash(directory: Path) -> str | None:
    """The config hash of a run directory's outputs (either Parquet file), or None."""
    for name in sweep.OUTPUTS:
        path = Path(directory) / name
        if not path.exists():  # (a new run's directory: pyarrow is not imported to say so)
            continue
        try:
            h = read_metadata(path).get("stbphd.config_hash")
        except Exception:  # noqa: BLE001 -- missing or unreadable: no run there
            continue
        if h:
            return h
    return None


def unusable(key: str, path) -> str | None:
    """`hydra.run.dir` / `hydra.sweep.dir` that cannot be a directory, as one line."""
    text = "" if path is None else str(path)
    if not text.strip():
        return f"{key}={text!r}: must name a directory (empty: the run would write here)"
    p = Path(text)
    if p.exists() and not p.is_dir():
        return f"{key}={text}: cannot be a run directory (a file is there)"
    q = p
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        return f"{key}={text}: cannot be a run directory ({q} is a file)"
    if not os.access(q, os.W_OK | os.X_OK):
        why = "read-only file system" if _read_only(q) else "not writable"
        return f"{key}={text}: cannot be a run directory ({q}: {why})"
    return None


def _read_only(p: Path) -> bool:
    try:
        return bool(os.statvfs(p).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def single(cfg: DictConfig) -> tuple[str | None, str | None]:
    """(a refusal, a note) for a single run into cfg.hydra.run.dir: refused if it holds a
    run of another config and not force; a note (run nothing) if it holds this config's
    complete run and not force."""
    d = cfg.hydra.run.dir
    problem = unusable("hydra.run.dir", d)
    if problem:
        return problem, None
    old = stored_hash(Path(d))
    if old is None or cfg.force:
        return None, None
    new = task_hash(cfg)
    if old != new:
        return (
            f"hydra.run.dir={d}: holds a run of another config (hash {old}, this one "
            f"{new}); give another hydra.run.dir, or force=true to replace it"
        ), None
    if sweep.is_complete(Path(d), new):
        return None, f"stbphd: {d} is complete for this config; force=true re-runs it"
    return None, None


def has_outputs(sweep_dir) -> bool:
    """Whether a job directory of `sweep_dir` holds a Parquet output."""
    root = Path(str(sweep_dir))
    return root.is_dir() and any(
        (p / name).exists() for p in root.iterdir() if p.is_dir() for name in sweep.OUTPUTS
    )


def foreign_jobs(sweep_dir, hashes: list[str], numbered: bool) -> str | None:
    """The first job directory of `sweep_dir` holding outputs of a config this sweep would
    not write there, as a refusal; or None. `hashes`: this sweep's jobs' in order;
    `numbered`: job i's directory is `i` (hydra.sweep.subdir's default), so directory i
    must hold job i's config (a directory past the sweep's jobs is left alone: re-running
    part of a sweep is fine); otherwise any of the sweep's."""
    root = Path(str(sweep_dir))
    if not root.is_dir():
        return None
    for job in sorted(p for p in root.iterdir() if p.is_dir()):
        old = stored_hash(job)
        if old is None:
            continue
        if numbered and job.name.isdigit():
            i = int(job.name)
            ok = i >= len(hashes) or hashes[i] == old
        else:
            ok = old in hashes
        if not ok:
            return (
                f"hydra.sweep.dir={root}: holds another sweep (its job {job.name}, config "
                f"hash {old}, is not this sweep's job there); give another hydra.sweep.dir, "
                "or force=true to replace it"
            )
    return None


class Created:
    """What a run adds to its directory, to remove if it fails: snapshot before the run
    (`Created(d)`), `remove()` after a failure."""

    def __init__(self, directory) -> None:
        self.dir = Path(str(directory)).absolute()
        self.new_dirs = []  # the directory and parents that did not exist, deepest first
        p = self.dir
        while not p.exists():
            self.new_dirs.append(p)
            p = p.parent
        self.before = set(os.listdir(self.dir)) if not self.new_dirs else set()

    def remove(self) -> None:
        if self.new_dirs:  # ours: everything in it is this run's (it held the lock)
            shutil.rmtree(self.dir, ignore_errors=True)
            for p in self.new_dirs[1:]:
                try:
                    p.rmdir()  # only if empty: another run may have started in it
                except OSError:
                    break
            return
        if not self.dir.is_dir():
            return
        for name in set(os.listdir(self.dir)) - self.before:
            p = self.dir / name
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
