"""One way to run trials: a chunk of trials goes through its source (the simulated open
loop, the closed loop, or a recording), the world's sensors, the filter's compiled kernel and
(in run.py) the metrics as arrays; one trial is a chunk of one.

    spec = resolve(cfg)            # the typed config (spec.py), once per job
    job = prepare(spec)            # what every chunk shares (job.py)
    arrays = run_chunk(job, [0, 1, 2])   # TrialArrays of three trials (chunk.py)

Every random number comes from draws.py (a function of seed, trial and stream), so a trial's
numbers do not depend on the chunk it runs in.
"""

from stbphd_cli.pipeline.chunk import run_chunk
from stbphd_cli.pipeline.job import Job, build_filter, prepare, with_filter
from stbphd_cli.pipeline.spec import TrialSpec, known_start, resolve

__all__ = [
    "Job",
    "TrialSpec",
    "build_filter",
    "known_start",
    "prepare",
    "resolve",
    "run_chunk",
    "with_filter",
]
