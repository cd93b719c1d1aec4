"""The online Tracker: the project's filters behind a per-update call for a live robot
(docs/online.md). `from stbphd_cli import Tracker` imports this package on first use."""

from stbphd_cli.online.estimate import Estimate
from stbphd_cli.online.tracker import Tracker

__all__ = ["Estimate", "Tracker"]
