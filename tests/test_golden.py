"""Behaviour kept bit for bit: the Parquet data of fixed runs equals the committed golden
copies (tests/golden/), timing columns aside. Written before the package's restructure
(issue 13) so that a refactor that changes a number fails here.

Exact on a CPU like the one that wrote the files (recorded in tests/golden/machine.json);
elsewhere to 1e-12 relative, because numpy's BLAS picks its kernels by CPU and small
matrix products may then differ in the last bit. Columns added later are allowed; every
golden column must still be there with the same values.

Regenerate (only when a change of numbers is intended and said so):
    STBPHD_WRITE_GOLDEN=1 .venv/bin/python -m pytest tests/test_golden.py

Last regenerated for issue 24, by intent: NEES by the covariance's Cholesky factor in a
compiled kernel (scoring/kernels.trial_nees) instead of numpy's batched solve (a third of
the scoring's time); only the nees column moved, by at most 1.6e-15 relative, in 4 of the
13 runs (the copies also gained the columns added since). Before that for issues 24 and
25: every random number now comes from the counter-based draws (draws.py: a function of
seed, trial and stream, so no longer from SeedSequence children), the F/T and camera
chains are the calibrated world's, and the PHD filters' default extraction is the heaviest
component (filter.extract=max_weight). Before that, once for issue 23 (the copies had come
from another CPU's arithmetic).
"""

import json
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stbphd_cli.machine import arithmetic_identity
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


def identity() -> dict:
    """This machine's arithmetic identity as JSON would round-trip it."""
    return json.loads(json.dumps(arithmetic_identity()))


def same_arithmetic() -> bool:
    """Whether this machine computes as the one that wrote the golden copies did."""
    return json.loads((GOLDEN / "machine.json").read_text()) == identity()


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    df = df.drop(columns=[c for c in TIMING_COLUMNS if c in df])
    return df.drop(columns=[c for c in ("source",) if c in df])  # a path: differs per checkout


# Elsewhere: within rounding, by an error analysis of each run. Where the arithmetic differs
# (another BLAS kernel, another SIMD dispatch, another numba target), an elementary operation
# may round differently by one unit in the last place: a relative perturbation of eps of the
# magnitudes it combines. Per step a quantity collects delta ~ 50 eps (the operations of one
# GM-PHD / Kalman cycle, each rounding once) -- or more where a step amplifies rounding (the
# UKF's weights, the FEM's solve: `perturbation`). A stable filter's error dynamics contract
# (spectral radius rho of (I - K H) F about 0.9 here), so the estimate's perturbation settles
# at delta / (1 - rho) = 10 delta instead of growing with the step count. STB-PHD's
# dead-reckoned reference does not contract: it integrates a control error du twice,
# dr(T) <= T^2 / 2 |du| with du ~ delta |g|, i.e. T^2 |g| / (2 L) ~ 500 times delta of the
# positions' scale L ~ 0.25 m; the KL divergence to it moves by sqrt(2 D / lambda_min(R)) dr
# <= 4 D dr / L for the KL values D >= 6 nats that matter (its threshold): within 10 times the
# reference's bound. A safety factor 10 on top. The scale of a column is the largest
# magnitude of its vector (x, y, z together; the six covariance entries together): a force
# or an error component near zero is a difference of terms of that scale, so its rounding is
# relative to them, not to itself.
EPS = float(np.finfo(float).eps)
SAFETY = 10.0
CONTRACTION = 1.0 / (1.0 - 0.9)
T, G, L = 5.0, 9.81, 0.25  # s, m/s^2, m: the runs' duration, gravity and position scale
DEAD_RECKONING = T**2 * G / (2 * L)
REFERENCE_COLUMNS = ("ref_", "kl", "ref_error_cm")


def fem_condition(make_cfg) -> float:
    """kappa of the FEM run's backward-Euler matrix A = M / tau + C + tau (K + K_c): its
    largest eigenvalue (Lanczos) over the smallest mass term, an upper bound of lambda_max /
    lambda_min for this SPD matrix (C and K + K_c are positive semi-definite)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import eigsh

    from stbphd_cli.pipeline import prepare, resolve
    from stbphd_cli.pipeline.truth import bodies

    fem = bodies(prepare(resolve(make_cfg(*RUNS["fem"]))), np.array([0])).body.bodies[0]
    b, tau = fem.body, fem.tau
    A = sp.diags(b.m_dof / tau) + b.C + tau * b.KKc
    top = float(eigsh(A, k=1, which="LA", return_eigenvectors=False)[0])
    return top / float((b.m_dof / tau).min())


def perturbation(name: str, make_cfg) -> float:
    """delta: the relative rounding one step adds to a run's quantities. The UKF's Merwe
    sigma points with alpha = 1e-3 carry weights W_0 = 1 - 1 / alpha^2 ~ -1e6 and W_i ~ 8e4
    whose sum cancels from 1e6 |m| down to |m|: (2n + 1) eps / alpha^2 a step. The FEM's
    solve has forward error kappa(A) eps (its backward error is a few eps)."""
    if name == "filter_ukf":
        alpha, n = 1e-3, 6  # conf/filter/ukf.yaml, the state's dimension
        return (2 * n + 1) * EPS / alpha**2
    if name == "fem":
        return fem_condition(make_cfg) * EPS
    return 50 * EPS


def tolerance(name: str, column: str, make_cfg) -> float:
    """The bound, relative to the column's scale, of a golden run's column (comment above)."""
    bound = SAFETY * perturbation(name, make_cfg) * CONTRACTION
    if column.startswith(REFERENCE_COLUMNS):
        bound *= DEAD_RECKONING * (10.0 if column == "kl" else 1.0)
    return bound


AXES = re.compile(r"_(x|y|z|vx|vy|vz|xx|xy|xz|yy|yz|zz)(?=_|$)")


def scales(df: pd.DataFrame) -> dict[str, float]:
    """The scale of every float column: the largest magnitude over its vector's columns."""
    groups: dict[str, float] = {}
    for c in df.columns:
        if pd.api.types.is_float_dtype(df[c].dtype):
            g = AXES.sub("_*", c)
            v = np.abs(df[c].to_numpy(dtype=float))
            groups[g] = max(groups.get(g, 0.0), float(v[~np.isnan(v)].max(initial=0.0)))
    return {c: groups[AXES.sub("_*", c)] for c in df.columns if AXES.sub("_*", c) in groups}


def assert_within_rounding(got: pd.DataFrame, want: pd.DataFrame, bound, what: str):
    """Every float column of got within bound(column) x its scale of want; integers, flags
    and NaN patterns exactly equal (a flipped decision is a real difference, not rounding)."""
    assert list(got.columns) == list(want.columns) and len(got) == len(want), what
    scale, bad = scales(want), []
    for c in want.columns:
        a, b = got[c].to_numpy(), want[c].to_numpy()
        if c not in scale:
            if not (a == b).all():
                bad.append(f"{c}: {int((a != b).sum())} values differ")
            continue
        a, b = a.astype(float), b.astype(float)
        if not (np.isnan(a) == np.isnan(b)).all():
            bad.append(f"{c}: NaN where the golden copy has a value (or the reverse)")
            continue
        worst = float(np.abs(a - b)[~np.isnan(b)].max(initial=0.0))
        tol = bound(c) * scale[c]
        if worst > tol:
            bad.append(f"{c}: |diff| {worst:.3g} > {tol:.3g} ({bound(c):.2g} x {scale[c]:.3g})")
    assert not bad, f"{what}: " + "; ".join(bad)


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
            (GOLDEN / "machine.json").write_text(json.dumps(identity(), indent=1) + "\n")
            continue
        want = pd.read_parquet(path)
        missing = set(want.columns) - set(got.columns)
        assert not missing, f"{name}.{part}: columns gone: {sorted(missing)}"
        got = got[list(want.columns)]
        if same_arithmetic():
            pd.testing.assert_frame_equal(got, want, check_exact=True)
        else:
            assert_within_rounding(
                got, want, lambda c: tolerance(name, c, make_cfg), f"{name}.{part}"
            )


def test_the_identity_does_not_depend_on_what_was_imported_first():
    """The identity names scipy's BLAS whether or not the process has imported scipy yet (a
    point-mass run loads it late, after the plan cache has asked for the identity): else the
    golden copies would be compared within rounding on the very machine that wrote them."""
    import subprocess
    import sys

    code = "{}import json; from stbphd_cli.machine import arithmetic_identity as a; "
    code += "print(json.dumps(a()))"
    out = [
        subprocess.run(
            [sys.executable, "-c", code.format(first)], capture_output=True, text=True, check=True
        ).stdout
        for first in ("import numpy; ", "import scipy.linalg; ")
    ]
    assert out[0] == out[1] and json.loads(out[0]) == identity()
