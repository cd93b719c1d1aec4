"""A load file (`stbphd identify --out`, or one written by hand) read and applied to a composed
config (`stbphd run load=PATH`). Its own module, without the recordings' readers: a run
that names no load, or a simulated one, does not import pandas for it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

LOAD_KEYS = ("mass_kg", "cog_m", "force_bias_n", "torque_bias_nm")


def read_load(path: str) -> dict:
    """A load file of `stbphd identify --out` (or written by hand: mass_kg at least),
    validated: ValueError names the file and the problem."""
    import yaml

    p = Path(path).expanduser()
    if not p.is_file():
        raise ValueError(f"load={path}: no such file")
    try:
        d = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"load={path}: not YAML ({' '.join(str(e).split())})") from None
    if not isinstance(d, dict) or "mass_kg" not in d:
        raise ValueError(f"load={path}: must be a mapping with mass_kg (stbphd identify --out)")
    out = {}
    for k in LOAD_KEYS:
        if k not in d:
            continue
        try:
            v = np.asarray(d[k], dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"load={path}: {k}={d[k]!r} is not a number") from None
        if v.shape != (() if k == "mass_kg" else (3,)) or not np.isfinite(v).all():
            want = "a finite number" if k == "mass_kg" else "3 finite numbers"
            raise ValueError(f"load={path}: {k}={d[k]!r}: must be {want}")
        out[k] = float(v) if k == "mass_kg" else [float(x) for x in v]
    if not out["mass_kg"] > 0:
        raise ValueError(f"load={path}: mass_kg={out['mass_kg']}: must be > 0")
    return out


def apply_load(cfg):
    """The composed config with its load file in place (load=PATH; in place, returned):
    meat.mass := mass_kg (the cut's mass: the simulator's and the filter's; a recording's
    filter mass), and for a recording recording.force_bias_n / torque_bias_nm := the
    file's biases (sensor frame), which the reader removes. The resolved config written
    with the results then says what ran."""
    if not cfg.get("load"):
        return cfg
    d = read_load(str(cfg.load))
    cfg.meat.mass = d["mass_kg"]
    if cfg.source.name == "recording":
        for k in ("force_bias_n", "torque_bias_nm"):
            if k in d:
                cfg.recording[k] = d[k]
    return cfg
