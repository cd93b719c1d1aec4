"""stbphd: centre-of-gravity trajectory prediction for grasped soft meat cuts."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("stbphd")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
