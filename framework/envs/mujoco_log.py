"""MuJoCo's warnings in the run's log, not in a MUJOCO_LOG.TXT in the user's working directory.

MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the current directory (seen with
gymnasium's HalfCheetah-v5 as it goes unstable). `route_mujoco_warnings` replaces it, process-wide,
with the `framework.envs.mujoco` logger, which reaches the run's log through Hydra's job logging
(`<run dir>/cli.log`) and stderr. dm_control installs a logging handler of its own when imported;
ours replaces it the same way, so both suites log alike.

PyOpenGL (imported where frames are drawn) logs at INFO that its optional C speed-up is absent,
which Hydra's INFO-level job logging would print in every filmed run: that logger is set to
WARNING here, so a run prints the framework's own lines.
"""
from __future__ import annotations

import logging

MUJOCO_LOG = logging.getLogger("framework.envs.mujoco")
# "No OpenGL_accelerate module loaded": frames are drawn by MuJoCo's renderer, not by PyOpenGL's calls.
logging.getLogger("OpenGL.acceleratesupport").setLevel(logging.WARNING)


class DropDeprecatedSettotalmass(logging.Filter):
    """MuJoCo >= 4 warns on cheetah.xml's `settotalmass` (dm_control's and gymnasium's) each time it
    compiles: noise for every run on cheetah."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "settotalmass" not in record.getMessage()


MUJOCO_LOG.addFilter(DropDeprecatedSettotalmass())


def _log_warning(message) -> None:
    MUJOCO_LOG.warning("MuJoCo: %s", message.decode(errors="replace") if isinstance(message, bytes) else message)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to MUJOCO_LOG from now on (a no-op without MuJoCo)."""
    try:
        import mujoco
    except ImportError:  # then no MuJoCo env can be built either
        return
    mujoco.set_mju_user_warning(_log_warning)
