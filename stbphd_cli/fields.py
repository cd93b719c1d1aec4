"""Config fields that carry their own documented range.

Every schema dataclass (a plugin's `Params`, a group's schema) declares its fields with
`param(default, ...)`: the allowed range lives next to the field, and `config.validate`
reads it from the dataclass metadata. A value is refused when it is not finite, outside its
bounds, not one of its choices, or (for lists) of the wrong length or with an element out of
range; `allowed` overrides the generated description where the rule is easier said in words.

    gamma: float = param(0.7, ge=0, le=1, doc="error-compensation weight (Table 2)")
    obs_var_cm2: List[float] = param([3.0, 3.0, 1.0], gt=0, length=3)
"""

from __future__ import annotations

import copy
import math
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from typing import Any, Callable, Iterator, Optional, Sequence

RANGE = "stbphd.range"


@dataclass(frozen=True)
class Range:
    """What a field accepts: numeric bounds (applied to every element of a list), choices,
    a list length (exact, or a minimum), `nullable`, an extra `rule` with its wording, and
    the field's unit and meaning (for the docs and --help)."""

    gt: Optional[float] = None
    ge: Optional[float] = None
    lt: Optional[float] = None
    le: Optional[float] = None
    choices: Optional[tuple] = None
    length: Optional[int] = None
    min_length: Optional[int] = None
    nullable: bool = False
    integer: bool = False
    rule: Optional[Callable[[Any], bool]] = None
    allowed: Optional[str] = None
    unit: str = ""
    doc: str = ""

    def describe(self) -> str:
        if self.allowed:
            return self.allowed
        if self.choices is not None:
            names = [str(c) for c in self.choices]
            text = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
        else:
            text = bounds_text(self.gt, self.ge, self.lt, self.le)
        if self.length is not None:
            text = f"{self.length} values" + (f" {text}" if text else "")
        elif self.min_length is not None:
            text = f">= {self.min_length} values" + (f" {text}" if text else "")
        if self.nullable:
            text += " (or null)"
        return text

    def accepts(self, value: Any) -> bool:
        if value is None:
            return self.nullable
        if isinstance(value, (list, tuple)):
            if self.length is not None and len(value) != self.length:
                return False
            if self.min_length is not None and len(value) < self.min_length:
                return False
            items: Sequence = value
        elif self.length is not None or self.min_length is not None:
            return False
        else:
            items = [value]
        for v in flatten(items):
            if not self.scalar_ok(v):
                return False
        return self.rule is None or bool(self.rule(value))

    def scalar_ok(self, v: Any) -> bool:
        if self.choices is not None:
            return v in self.choices
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return self.gt is None and self.ge is None and self.lt is None and self.le is None
        if isinstance(v, float) and not math.isfinite(v):
            return False
        if self.integer and not float(v).is_integer():
            return False
        return not (
            (self.gt is not None and not v > self.gt)
            or (self.ge is not None and not v >= self.ge)
            or (self.lt is not None and not v < self.lt)
            or (self.le is not None and not v <= self.le)
        )


def flatten(items: Sequence) -> Iterator[Any]:
    for v in items:
        if isinstance(v, (list, tuple)):
            yield from flatten(v)
        else:
            yield v


def num(x: float) -> str:
    return f"{x:g}"


def bounds_text(gt, ge, lt, le) -> str:
    lo = (gt, "(") if gt is not None else (ge, "[") if ge is not None else None
    hi = (lt, ")") if lt is not None else (le, "]") if le is not None else None
    if lo and hi:
        return f"in {lo[1]}{num(lo[0])}, {num(hi[0])}{hi[1]}"
    if lo:
        return f"{'>' if gt is not None else '>='} {num(lo[0])}"
    if hi:
        return f"{'<' if lt is not None else '<='} {num(hi[0])}"
    return ""


def param(default: Any = MISSING, **range_kw: Any) -> Any:
    """A dataclass field with a Range in its metadata (list defaults are copied per
    instance, as default_factory would)."""
    rng = Range(**range_kw)
    meta = {RANGE: rng}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: copy.deepcopy(d), metadata=meta)
    return field(default=default, metadata=meta)


def ranges(schema: type) -> Iterator[tuple[str, Range]]:
    """(field name, Range) of every ranged field of a schema dataclass."""
    if not is_dataclass(schema):
        return
    for f in fields(schema):
        r = f.metadata.get(RANGE)
        if r is not None:
            yield f.name, r
