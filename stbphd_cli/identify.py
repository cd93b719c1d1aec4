"""`stbphd identify RECORDING [recording.KEY=VALUE ...] [--out load.yaml]`: the held load
(mass, CoG in the sensor frame, force and torque bias, each with its standard error) from
the static stretches of a recording (recordings/identify.py), as a table and a YAML file
that `stbphd run load=PATH` takes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stbphd_cli.recordings.checks import check_order
from stbphd_cli.recordings.identify import (
    LoadEstimate,
    StaticRule,
    gravity_in_sensor,
    label_runs,
    static_stretches,
)
from stbphd_cli.recordings.identify import identify_load as solve
from stbphd_cli.recordings.readers import (
    FORCE,
    TORQUE,
    RecordingError,
    RecordingParams,
    check_values,
    read,
)


def recording_params(path: str, overrides: list[str]) -> RecordingParams:
    """RecordingParams of `path` with `recording.KEY=VALUE` overrides, typed by OmegaConf
    and range-checked (a bad one raises ValueError naming it)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.fields import ranges

    dots = []
    for o in overrides:
        key, eq, value = o.partition("=")
        if not eq or not key.startswith("recording."):
            raise ValueError(f"{o}: expected recording.KEY=VALUE")
        dots.append(f"{key.removeprefix('recording.')}={value}")
    try:
        node = OmegaConf.merge(OmegaConf.structured(RecordingParams), OmegaConf.from_dotlist(dots))
    except OmegaConfBaseException as e:
        raise ValueError(" ".join(str(e).split("\n")[0].split())) from None
    node.path = path
    rc = RecordingParams(**OmegaConf.to_container(node))
    for name, rng in ranges(RecordingParams):
        if not rng.accepts(getattr(rc, name)):
            raise ValueError(f"recording.{name}={getattr(rc, name)!r}: must be {rng.describe()}")
    return rc


def identify_recording(
    rc: RecordingParams,
    rule: StaticRule | None = None,
    static_column: str | None = None,
    max_condition: float = 30.0,
) -> LoadEstimate:
    """Read the recording, find its static stretches (the rule, or a 0/1 column) and
    solve for the load. Raises RecordingError on a bad file, too few static samples or a
    mass that is not positive (the force columns of the other sign: the hint names
    recording.force_sign)."""
    from stbphd_cli.recordings.orientation import sensor_orientation, wrench_in_sensor

    rule = StaticRule() if rule is None else rule
    path = Path(str(rc.path)).expanduser()
    df, at = read(path, rc)
    missing = [c for c in ["time", *FORCE, *TORQUE] if c not in df.columns]
    if missing:
        raise RecordingError(f"{path}: missing column(s) {', '.join(missing)}")
    check_values(path, df, at)  # finite, no corrupt magnitudes: as a run's reader checks
    t = df["time"].to_numpy(dtype=float)
    check_order(path, t, at)
    R = sensor_orientation(path, df, rc, at)
    F_s, T_s = wrench_in_sensor(
        df[FORCE].to_numpy(dtype=float), df[TORQUE].to_numpy(dtype=float), R, rc
    )
    if static_column is not None:
        if static_column not in df.columns:
            raise RecordingError(f"{path}: no column {static_column!r} (--static-column)")
        labels = label_runs(df[static_column].fillna(0).to_numpy() != 0, 1)
    else:
        labels = static_stretches(t, F_s, R, rule)
    keep = labels >= 0
    if keep.sum() < 4:
        raise RecordingError(
            f"{path}: {int(keep.sum())} static samples (rule: {rule}); hold the load still at "
            "several poses, relax the rule (--force-rate, --angular-rate) or give --static-column"
        )
    g_s = gravity_in_sensor(np.ascontiguousarray(R[keep]))
    est = solve(F_s[keep], T_s[keep], g_s, labels[keep], max_condition)
    if not est.mass_kg > 0:  # F = -m g_s + b_F: the raw reading gives -m
        sign = float(rc.force_sign)
        raise RecordingError(
            f"{path}: identified mass {est.mass_kg:.5g} kg is not positive: the force columns "
            "look like the raw sensor reading (the load's force on the sensor, the other "
            f"sign): set recording.force_sign={-sign:g}"
        )
    return est


def table(est: LoadEstimate, title: str):
    """The estimate as a rich Table: value, standard error and 95 % interval."""
    from rich.table import Table

    tab = Table(title=title)
    for col in ("parameter", "estimate", "std. error", "95 % interval"):
        tab.add_column(col, justify="left" if col == "parameter" else "right")
    rows = [("mass (kg)", [est.mass_kg], [est.mass_kg_se])]
    for name, unit, v, se in (
        ("CoG", "m", est.cog_m, est.cog_m_se),
        ("force bias", "N", est.force_bias_n, est.force_bias_n_se),
        ("torque bias", "N m", est.torque_bias_nm, est.torque_bias_nm_se),
    ):
        rows += [(f"{name} {a} ({unit})", [v[i]], [se[i]]) for i, a in enumerate("xyz")]
    for name, (v,), (se,) in rows:
        tab.add_row(name, f"{v:.5g}", f"{se:.2g}", f"[{v - 1.96 * se:.5g}, {v + 1.96 * se:.5g}]")
    tab.caption = (
        f"{est.n_samples} static samples in {est.pose_rms.shape[0]} stretches; residual rms "
        f"{est.force_rms_n:.3g} N, {est.torque_rms_nm:.3g} N m; condition number "
        f"{est.condition:.3g}"
    )
    return tab


def pose_table(est: LoadEstimate):
    """The residual rms of every static stretch (a bad pose stands out)."""
    from rich.table import Table

    tab = Table(title="residual per pose")
    for col in ("pose", "samples", "force rms (N)", "torque rms (N m)"):
        tab.add_column(col, justify="right")
    for i, (n, f, t) in enumerate(est.pose_rms):
        tab.add_row(str(i), str(int(n)), f"{f:.3g}", f"{t:.3g}")
    return tab
