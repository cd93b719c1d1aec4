"""The Hydra configs, shipped in the wheel as stbphd_cli.conf (found via importlib.resources)."""
