"""What a Tracker runs, from the CLI's own config: the registered filter (built as
`stbphd run source=recording` builds it), its prior covariance, the process noise it is told,
its seeds and the wrench glue. Two ways in:

- `from_keywords(filter, mass_kg, params)`: the Tracker's SI keywords. A filter parameter
  keeps its config name with the unit made SI (`init_pos_std_cm` -> `init_pos_std_m`,
  `_cm_s` -> `_m_s`, `_cm2` -> `_m2`); a few keys of other sections have SI names of their
  own (KEYWORDS). Each value is checked against the field's range (fields.param) in SI,
  then becomes an override of the CLI's config.
- `from_overrides(overrides)`: the CLI's keys as `stbphd run` takes them.

Both compose the project's Hydra config with `source=recording` (the Tracker is a recording
that arrives live: the world is the one the data come from, so world=ideal) and validate it
as `stbphd run` does; every problem is a ValueError naming the key and its range.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Sequence

import numpy as np

from stbphd_cli.fields import Range, ranges
from stbphd_cli.online.kernels import GLUE
from stbphd_cli.units import GRAVITY, from_cm

LIVE = "__live__"  # recording.path of a live stream (no file is read)
AUTO_MASS = "auto"
# a filter parameter's unit suffix in the config -> (SI suffix, SI value -> config value)
UNIT_SUFFIXES = (("_cm_s2", "_m_s2", 100.0), ("_cm_s", "_m_s", 100.0), ("_cm2", "_m2", 1e4),
                 ("_cm", "_m", 100.0))  # fmt: skip
# Tracker keywords of other sections: SI name -> (config key, SI value -> config value)
KEYWORDS = {
    "force_std_n": ("sensor.force_std", 1.0),
    "obs_var_m2": ("sensor.obs_var_cm2", 1e4),
    "initial_speed_m_s": ("meat.initial_speed_cm_s", 100.0),
    "force_sign": ("recording.force_sign", 1.0),
    "force_bias_n": ("recording.force_bias_n", 1.0),
    "wrench_frame": ("recording.wrench_frame", 1.0),
    "seed": ("seed", 1.0),
}
MASS_RANGE = Range(ge=0.01, le=1000, unit="kg")
# recording.* keys the Tracker honours (the wrench glue); the others shape a file's stream
GLUE_KEYS = ("force_sign", "force_bias_n", "wrench_frame", "sensor_rotation_rpy_deg")


@dataclass(frozen=True)
class Setup:
    """name: the registry name; filt the built filter; P0 (6, 6) its prior covariance;
    noise (2,) [q, q_miss]; seeds (1,) uint64; glue (GLUE,) the wrench glue constants
    (online/kernels.py); v0 (3,) the velocity a camera-initialised state starts with; cfg
    the composed config; job the pipeline's Job (its recording for `stbphd track`)."""

    name: str
    filt: Any
    P0: np.ndarray
    noise: np.ndarray
    seeds: np.ndarray
    glue: np.ndarray
    v0: np.ndarray
    cfg: Any
    job: Any

    @property
    def stb(self) -> bool:
        return self.name == "stb_phd"


def si_name(name: str) -> tuple[str, float]:
    """A config field's Tracker keyword and the factor from SI to the config's unit."""
    for suffix, si, factor in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return name[: -len(suffix)] + si, factor
    return name, 1.0


def scaled(rng: Range, factor: float) -> Range:
    """The range of a config field in SI (bounds / factor)."""
    if factor == 1.0:
        return rng
    div = lambda b: None if b is None else b / factor  # noqa: E731
    return replace(rng, gt=div(rng.gt), ge=div(rng.ge), lt=div(rng.lt), le=div(rng.le))


def to_config(value: Any, factor: float) -> Any:
    """An SI value in the config's unit (numbers and lists of numbers scaled)."""
    if factor == 1.0 or value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        return [to_config(v, factor) for v in np.asarray(value, dtype=float).tolist()]
    return float(value) * factor


def override_value(v: Any) -> str:
    """A value as Hydra's override grammar reads it."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ",".join(override_value(x) for x in list(v)) + "]"
    if isinstance(v, (int, float, np.number)):
        return repr(float(v)) if isinstance(v, (float, np.floating)) else str(int(v))
    return str(v)


def plain(v: Any) -> Any:
    """numpy values as Python ones (a range check and Hydra expect lists and floats)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    return v


def check_keyword(key: str, value: Any, rng: Range | None, factor: float) -> None:
    """ValueError naming the keyword and its range (in SI) when `value` is outside it."""
    if rng is None:
        return
    if not rng.accepts(to_config(value, factor)):
        unit = f" ({scaled_unit(rng.unit, factor)})" if rng.unit else ""
        raise ValueError(f"{key}={value!r}: must be {scaled(rng, factor).describe()}{unit}")


def scaled_unit(unit: str, factor: float) -> str:
    return {"cm": "m", "cm/s": "m/s", "cm^2": "m^2", "cm/s^2": "m/s^2"}.get(unit, unit) if (
        factor != 1.0
    ) else unit  # fmt: skip


def filter_keywords(name: str) -> dict[str, tuple[str, float, Range | None]]:
    """SI keyword -> (config field, factor, range) of every parameter of filter `name`."""
    from stbphd_cli.plugins import load_plugins
    from stbphd_cli.registry import FILTERS

    load_plugins()
    Params = FILTERS.get(name).Params
    rngs = dict(ranges(Params))
    out = {}
    for f in fields(Params):
        if f.name in ("name", "family"):
            continue
        key, factor = si_name(f.name)
        out[key] = (f.name, factor, rngs.get(f.name))
    return out


def section_range(key: str) -> Range | None:
    """The range of a dotted config key of a RunSchema section (sensor.force_std ...)."""
    from stbphd_cli.config import RunSchema

    if "." not in key:
        return dict(ranges(RunSchema)).get(key)
    section, name = key.split(".", 1)
    schema = RunSchema.__dataclass_fields__[section].default_factory
    return dict(ranges(schema)).get(name)


def keyword_overrides(name: str, mass_kg: Any, params: dict[str, Any]) -> list[str]:
    """The CLI overrides of the Tracker's SI keywords (module docstring), each checked."""
    from stbphd_cli.plugins import load_plugins
    from stbphd_cli.registry import FILTERS

    load_plugins()
    known = filter_keywords(name) if name in FILTERS.names() else None
    if known is None:
        raise ValueError(
            f"filter={name!r}: unknown filter; available: {', '.join(FILTERS.names())}"
        )
    if mass_kg is None:
        raise ValueError(f"mass_kg: required, the held cut's mass (kg, {MASS_RANGE.describe()})")
    check_keyword("mass_kg", plain(mass_kg), MASS_RANGE, 1.0)
    out = [f"filter={name}", f"mass={override_value(float(mass_kg))}"]
    for key, value in params.items():
        value = plain(value)
        if key in known:
            field, factor, rng = known[key]
            if rng is None and not isinstance(value, bool):
                raise ValueError(f"{key}={value!r}: must be true or false")
            check_keyword(key, value, rng, factor)
            out.append(f"filter.{field}={override_value(to_config(value, factor))}")
        elif key in KEYWORDS:
            cfg_key, factor = KEYWORDS[key]
            check_keyword(key, value, section_range(cfg_key), factor)
            out.append(f"{cfg_key}={override_value(to_config(value, factor))}")
        else:
            allowed = sorted([*known, *KEYWORDS])
            raise ValueError(
                f"{key}: not a parameter of the {name} Tracker; allowed: {', '.join(allowed)}"
            )
    if "reference_anchor" in known and "reference_anchor" not in params:
        out.append("filter.reference_anchor=posterior")  # the Tracker's default: no drift
    return out


def compose(overrides: Sequence[str]):
    """The project's config composed with `overrides` as `stbphd run` composes it, and
    validated; any problem a ValueError of one line."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException, MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from stbphd_cli.config import register_configs, validate
    from stbphd_cli.load_file import apply_load
    from stbphd_cli.resources import config_dir, one_line

    register_configs()
    try:
        if GlobalHydra.instance().is_initialized():
            cfg = hydra_compose("config", overrides=list(overrides))
        else:
            with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
                cfg = hydra_compose("config", overrides=list(overrides))
        errors = validate(cfg)
        if errors:
            raise ValueError("; ".join(errors))
        cfg = apply_load(cfg)
    except MissingConfigException as e:
        group, opts = str(e.missing_cfg_file or "").split("/")[0], sorted(e.options or [])
        raise ValueError(f"{group}: unknown option; available: {', '.join(opts)}") from None
    except (HydraException, OmegaConfBaseException, KeyError) as e:
        raise ValueError(one_line(e)) from None
    if cfg.mass == AUTO_MASS:
        raise ValueError("mass=auto: the Tracker needs the cut's mass (mass=KG or load=FILE)")
    return cfg


def live_overrides(overrides: Sequence[str]) -> list[str]:
    """A live stream's overrides: source=recording with no file behind it."""
    path = [o for o in overrides if o.split("=", 1)[0].lstrip("+") == "recording.path"]
    return ["source=recording", *([] if path else [f"recording.path={LIVE}"]), *overrides]


def setup_of(cfg, orientation_xyzw: Sequence[float] | None = None, load: bool = False) -> Setup:
    """What a Tracker runs for the composed config (module docstring); load: read the
    recording (recording.path) as `stbphd run source=recording` does (Setup.job.recording).
    orientation_xyzw: the sensor's fixed orientation (else recording.sensor_rotation_rpy_deg)."""
    from stbphd_cli.config import SourceParams
    from stbphd_cli.pipeline import filtering, prepare, resolve

    spec = resolve(cfg)
    job = prepare(spec if load else replace(spec, source=SourceParams("simulator")))
    mass = np.array([job.mass])
    noise = filtering.process_noise(job, job.filt, mass)[0]
    seeds = filtering.filter_seeds(spec.seed, np.array([0]))
    v0 = np.array([0.0, 0.0, from_cm(float(spec.meat.initial_speed_cm_s))])
    glue = glue_constants(job.mass, spec.recording, noise, orientation_xyzw)
    return Setup(spec.filter.name, job.filt, job.P0, noise, seeds, glue, v0, cfg, job)


def glue_constants(mass: float, rc, noise: np.ndarray, orientation_xyzw=None) -> np.ndarray:
    """The glue constants (online/kernels.py) of the recording section's conventions."""
    from scipy.spatial.transform import Rotation

    if orientation_xyzw is not None:
        R = Rotation.from_quat(np.asarray(orientation_xyzw, dtype=float)).as_matrix()
    else:
        R = Rotation.from_euler("xyz", list(rc.sensor_rotation_rpy_deg), degrees=True).as_matrix()
    g = np.zeros(GLUE)
    g[0], g[1:4], g[4] = mass, GRAVITY, float(rc.force_sign)
    g[5:8] = np.asarray(rc.force_bias_n, dtype=float)
    g[8] = 1.0 if str(rc.wrench_frame) == "world" else 0.0
    g[9:18] = R.ravel()
    g[18:20] = noise
    return g


def world_glue(g: np.ndarray) -> np.ndarray:
    """The glue of forces already in the world frame, signed and unbiased (what the
    recording reader hands over): u = F / M + g."""
    g = g.copy()
    g[4], g[5:8], g[8], g[9:18] = 1.0, 0.0, 1.0, np.eye(3).ravel()
    return g


def from_keywords(name: str, mass_kg: Any, params: dict, orientation_xyzw=None) -> Setup:
    return setup_of(
        compose(live_overrides(keyword_overrides(name, mass_kg, params))), orientation_xyzw
    )


def from_overrides(overrides: Sequence[str], orientation_xyzw=None) -> Setup:
    keys = [o.split("=", 1)[0].lstrip("+") for o in overrides]
    for o, k in zip(overrides, keys, strict=True):
        if k.startswith("recording.") and k.split(".", 1)[1] not in GLUE_KEYS:
            raise ValueError(
                f"{o}: shapes a recording file's stream; the Tracker takes the samples as "
                f"they come (its recording keys: {', '.join(GLUE_KEYS)})"
            )
    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ValueError(
            f"{bad[0]!r}: an override is key=value (stbphd run --cfg job lists the keys)"
        )
    return setup_of(compose(live_overrides(list(overrides))), orientation_xyzw)
