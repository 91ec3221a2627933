import os

import pytest

from tests.helpers import make_cfg

os.environ.setdefault("MUJOCO_GL", "disable")


@pytest.fixture
def cfg_factory():
    return make_cfg
