"""MuJoCo's warnings go to the run's log (the `framework.envs.mujoco` logger), never to a
MUJOCO_LOG.TXT in the working directory."""
import logging
import os
import subprocess
import sys

import mujoco
import numpy as np
from omegaconf import OmegaConf

from framework.envs import make_env
from tests.helpers import ROOT

LOGGER = "framework.envs.mujoco"


def logged(caplog, fragment):
    return [r for r in caplog.records if r.name == LOGGER and fragment in r.getMessage()]


def test_an_unstable_gymnasium_mujoco_env_warns_in_the_log_not_in_the_working_directory(tmp_path, monkeypatch,
                                                                                         caplog):
    monkeypatch.chdir(tmp_path)
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        env = make_env(OmegaConf.create({"suite": "gym", "id": "HalfCheetah-v5"}), 0)
        env.reset(seed=0)
        env.env.unwrapped.data.qvel[:] = np.nan  # MuJoCo warns "Nan, Inf or huge value in QVEL" on the next step
        env.step(np.zeros(env.n_dims, np.int64))
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert logged(caplog, "QVEL")
    assert not logged(caplog, "settotalmass")  # the deprecation notice on every compile of cheetah.xml is dropped


def test_building_a_dm_control_env_keeps_the_warnings_in_our_log(tmp_path, monkeypatch, caplog):
    # Importing dm_control installs its own handler; make_env puts ours back.
    monkeypatch.chdir(tmp_path)
    make_env(OmegaConf.create({"suite": "dmc", "domain": "cartpole", "task": "swingup"}), 0)
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='hinge'/><geom size='.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qvel[:] = np.nan
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        mujoco.mj_step(model, data)
    assert logged(caplog, "QVEL") and not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_pyopengl_says_nothing_at_info_level_in_a_run(tmp_path):
    """A filmed run's log (Hydra's root logger at INFO) holds no "No OpenGL_accelerate module loaded"."""
    code = ("import logging; logging.basicConfig(level=logging.INFO); {} import OpenGL.GL")
    env = {**os.environ, "PYTHONPATH": ROOT, "PYOPENGL_PLATFORM": "egl"}
    bare, framework = (subprocess.run([sys.executable, "-c", code.format(first)], capture_output=True, text=True,
                                      cwd=tmp_path, env=env, timeout=120)
                       for first in ("", "import framework.envs;"))
    assert "OpenGL_accelerate" in bare.stderr  # PyOpenGL's own line, without the framework
    assert "OpenGL_accelerate" not in framework.stderr and framework.returncode == 0, framework.stderr
