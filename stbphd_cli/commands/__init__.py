"""What every command shares: the exit code and one-line message of bad input, and the
Hydra config directory. A command is a module here with main(argv) -> exit code, listed
(with its one-line summary) in cli.COMMANDS and cli.SUMMARIES."""

from __future__ import annotations

import sys

EXIT_USAGE = 2


def config_dir() -> str:
    """The Hydra config directory: the package stbphd_cli.conf (the top-level conf/ of the
    source tree, shipped inside the wheel), found through importlib.resources."""
    from importlib.resources import files

    d = files("stbphd_cli.conf")
    if not d.joinpath("config.yaml").is_file():
        raise FileNotFoundError(f"no Hydra config.yaml in {d}")
    return str(d)


def fail(message: str) -> int:
    print(f"stbphd: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def one_line(exc: BaseException) -> str:
    """First meaningful line of an exception and of its cause, joined."""
    parts = []
    while exc is not None and len(parts) < 2:
        text = " ".join(str(exc).split())
        if text and text not in parts:
            parts.append(text)
        exc = exc.__cause__
    return ": ".join(parts)
