"""What the entry points share and that must load fast (no numpy, no Hydra): the Hydra
config directory shipped in the package, and an exception as the one line the CLI and the
Tracker print."""

from __future__ import annotations


def config_dir() -> str:
    """The Hydra config directory: the package stbphd_cli.conf (the top-level conf/ of the
    source tree, shipped inside the wheel), found through importlib.resources."""
    from importlib.resources import files

    d = files("stbphd_cli.conf")
    if not d.joinpath("config.yaml").is_file():
        raise FileNotFoundError(f"no Hydra config.yaml in {d}")
    return str(d)


def one_line(exc: BaseException) -> str:
    """First meaningful line of an exception and of its cause, joined."""
    parts = []
    while exc is not None and len(parts) < 2:
        text = " ".join(str(exc).split())
        if text and text not in parts:
            parts.append(text)
        exc = exc.__cause__
    return ": ".join(parts)
