"""Name -> implementation registries. A plugin module registers itself here with a
decorator; `plugins.py` lists the plugin modules (this module imports none of them), so a
new filter, dynamics backend, dropout scenario or controller is one module added there plus
one YAML file in conf/<group>/. Parquet stores the registry name."""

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
        try:
            return self._items[name]
        except KeyError:
            raise KeyError(
                f"unknown {self.kind} {name!r}; available: {', '.join(sorted(self._items))}"
            ) from None

    def names(self) -> list[str]:
        return sorted(self._items)


FILTERS: Registry = Registry("filter")
DYNAMICS: Registry = Registry("dynamics")
DROPOUT: Registry = Registry("dropout")
CONTROLLERS: Registry = Registry("controller")
