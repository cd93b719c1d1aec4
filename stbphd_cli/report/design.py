"""The pre-registered design of `stbphd reproduce`: conf/claims.yaml (shipped as package data
stbphd_cli.conf), read into frozen dataclasses and checked once. Each claim names its metric,
direction, smallest effect of interest (sesoi), family, worlds, settings and its N; each
experiment its trial counts for the confirmatory design, the `--quick` smoke design and the
pilot whose seed the confirmatory run never reuses (docs/metrics.md, "Deciding a claim")."""

from __future__ import annotations

from dataclasses import dataclass, field

KINDS = ("versus", "optimum", "trend", "drift", "mismatch")
DIRECTIONS = {"lower": -1, "higher": 1, "equal": 0, "paper": None}
MODES = ("design", "quick", "pilot")


class DesignError(ValueError):
    """A malformed design file: one line naming the entry, the value and what is allowed."""


@dataclass(frozen=True)
class Experiment:
    name: str
    design: int
    quick: int
    pilot: int
    cap: int  # the most trials the power analysis may ask of it (the budget)
    repeats: dict[str, int] = field(default_factory=dict)  # timing: runs per job, per mode

    def trials(self, mode: str) -> int:
        return {"design": self.design, "quick": self.quick, "pilot": self.pilot}[mode]


@dataclass(frozen=True)
class ClaimSpec:
    """One pre-registered claim group; `expand` in claims.py turns it into rows (per world,
    setting, reading or knob, and per compared method)."""

    id: str
    kind: str
    claim: str
    experiment: str
    metric: str
    direction: str
    sesoi: float
    n: int
    family: str
    worlds: tuple[str, ...] = ("ideal", "paper")
    estimand: str = "trimmed_mean_20"
    subject: str = "stb_phd"
    versus: tuple[str, ...] = ()
    settings: tuple[str, ...] = ("paper", "fair")
    controller: str = "none"
    factor: str = ""
    covariates: tuple[str, ...] = ()
    best: str | float = ""
    against: tuple[float, ...] = ()
    gammas: tuple[float, ...] = ()
    readings: tuple[str, ...] = ()
    series: str = ""
    paper_metric: str = ""  # the paper's column a direction `paper` is read from (default: metric)
    paper_claim: bool = True  # False: our own checks (sanity filters, the mismatch map)
    unit: str = ""

    @property
    def sign(self) -> int | None:
        return DIRECTIONS[self.direction]

    @property
    def timing(self) -> bool:
        return self.metric == "comp_time_s"


@dataclass(frozen=True)
class Design:
    alpha: float
    seed: int
    pilot_seed: int
    experiments: dict[str, Experiment]
    claims: tuple[ClaimSpec, ...]


def _tuple(v) -> tuple:
    return tuple(v) if isinstance(v, (list, tuple)) else (v,)


def parse(doc: dict) -> Design:
    """The design of a parsed claims.yaml; DesignError on the first bad entry."""
    if not isinstance(doc, dict):
        raise DesignError("claims.yaml: not a mapping")
    exps = {}
    for name, e in (doc.get("experiments") or {}).items():
        try:
            exps[name] = Experiment(
                name,
                int(e["design"]),
                int(e["quick"]),
                int(e["pilot"]),
                int(e.get("cap", e["design"])),
                {k: int(v) for k, v in (e.get("repeats") or {}).items()},
            )
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise DesignError(
                f"claims.yaml: experiment {name}: needs integer design, quick and pilot trial "
                f"counts ({err})"
            ) from None
        if exps[name].repeats and set(exps[name].repeats) != set(MODES):
            raise DesignError(
                f"claims.yaml: experiment {name}: repeats needs a count for each of {MODES}"
            )
        if min(exps[name].design, exps[name].quick, exps[name].pilot) < 2:
            raise DesignError(f"claims.yaml: experiment {name}: trial counts must be >= 2")
    claims, seen = [], set()
    fields_ = set(ClaimSpec.__dataclass_fields__)
    for c in doc.get("claims") or []:
        cid = c.get("id", "?") if isinstance(c, dict) else "?"
        if not isinstance(c, dict) or cid in seen:
            raise DesignError(f"claims.yaml: claim {cid}: a mapping with a unique id")
        seen.add(cid)
        extra = set(c) - fields_
        if extra:
            raise DesignError(f"claims.yaml: claim {cid}: unknown keys {sorted(extra)}")
        kw = {
            k: _tuple(v) if isinstance(ClaimSpec.__dataclass_fields__[k].default, tuple) else v
            for k, v in c.items()
        }
        kw.setdefault("family", cid)
        kw.setdefault("paper_metric", kw.get("metric", ""))
        try:
            spec = ClaimSpec(**kw)
        except TypeError as err:
            raise DesignError(f"claims.yaml: claim {cid}: {err}") from None
        if spec.kind not in KINDS:
            raise DesignError(f"claims.yaml: claim {cid}: kind={spec.kind}, allowed {KINDS}")
        if spec.direction not in DIRECTIONS:
            raise DesignError(
                f"claims.yaml: claim {cid}: direction={spec.direction}, allowed {list(DIRECTIONS)}"
            )
        if not (isinstance(spec.sesoi, (int, float)) and spec.sesoi > 0):
            raise DesignError(f"claims.yaml: claim {cid}: sesoi={spec.sesoi}, must be > 0")
        exp = exps.get(spec.experiment)
        if exp is None:
            raise DesignError(f"claims.yaml: claim {cid}: experiment {spec.experiment} not listed")
        if not 2 <= int(spec.n) <= exp.design:
            raise DesignError(
                f"claims.yaml: claim {cid}: n={spec.n}, must be in [2, {exp.design}] "
                f"(the design trials of {spec.experiment})"
            )
        claims.append(spec)
    return Design(
        float(doc.get("alpha", 0.05)),
        int(doc.get("seed", 0)),
        int(doc.get("pilot_seed", 1000)),
        exps,
        tuple(claims),
    )


def load_design(text: str | None = None) -> Design:
    """conf/claims.yaml (the package's copy unless `text` is given)."""
    import yaml

    if text is None:
        from importlib.resources import files

        text = files("stbphd_cli.conf").joinpath("claims.yaml").read_text()
    try:
        return parse(yaml.safe_load(text))
    except yaml.YAMLError as err:
        raise DesignError(f"claims.yaml: not YAML: {' '.join(str(err).split())[:120]}") from None
