"""What every command shares: the exit code and one-line message of bad input, and the
Hydra config directory. A command is a module here with main(argv) -> exit code, listed
(with its one-line summary) in cli.COMMANDS and cli.SUMMARIES."""

from __future__ import annotations

import sys

from stbphd_cli.resources import config_dir, one_line  # noqa: F401 (re-exported)

EXIT_USAGE = 2


def fail(message: str) -> int:
    print(f"stbphd: error: {message}", file=sys.stderr)
    return EXIT_USAGE
