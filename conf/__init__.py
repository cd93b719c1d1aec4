"""The Hydra configs, shipped in the wheel as stbphd_cli.conf (found through importlib.resources)."""
