import os

import pytest
from hydra import compose, initialize_config_dir

from framework.cli import CONF_DIR

os.environ.setdefault("MUJOCO_GL", "disable")


def make_cfg(*overrides: str):
    """The config `python -m framework <overrides>` would run (out_dir excepted)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose("config", overrides=list(overrides))


@pytest.fixture
def cfg_factory():
    return make_cfg
