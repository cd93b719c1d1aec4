"""Name -> implementation registries: a new filter, dynamics backend or dropout scenario is
one module that registers itself here plus one YAML file in conf/<group>/."""

from __future__ import annotations

from typing import Callable, Generic, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        def deco(obj: T) -> T:
            if name in self._items:
                raise ValueError(f"{self.kind} {name!r} registered twice")
            self._items[name] = obj
            return obj

        return deco

    def get(self, name: str) -> T:
        if name not in self._items:
            load_plugins()  # e.g. in a fresh launcher worker process that only unpickled the task
        try:
            return self._items[name]
        except KeyError:
            raise KeyError(
                f"unknown {self.kind} {name!r}; available: {', '.join(sorted(self._items))}"
            ) from None

    def names(self) -> list[str]:
        load_plugins()
        return sorted(self._items)


FILTERS: Registry = Registry("filter")
DYNAMICS: Registry = Registry("dynamics")
DROPOUT: Registry = Registry("dropout")
CONTROLLERS: Registry = Registry("controller")


def load_plugins() -> None:
    """Import the modules that register themselves (kept explicit: no entry-point magic)."""
    from stbphd_cli import controller, dropout  # noqa: F401
    from stbphd_cli.dynamics import fem, point_mass  # noqa: F401
    from stbphd_cli.filters import (gm_phd, kalman, lmb, phd_ha, smc_phd, starting_point,  # noqa: F401
                                    stb_phd, tpmbm)
