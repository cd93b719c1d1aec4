import pytest
from hydra import compose, initialize_config_dir
from hydra_plugins.stbphd.interleaved_launcher import register as register_launcher

from stbphd_cli.cli import config_dir
from stbphd_cli.config import register_configs

register_configs()
register_launcher()  # as `stbphd run` does: the timing experiments name it


@pytest.fixture(scope="session")
def make_cfg():
    """Compose the project's config with overrides, as `stbphd run` would."""

    def _make(*overrides: str):
        with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
            return compose("config", overrides=list(overrides))

    return _make
