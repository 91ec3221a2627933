"""Frames of an env's episodes drawn offscreen (no display): the headless OpenGL backend and MuJoCo's renderer.

Backend (`gl_backend`): MUJOCO_GL where it names one (egl, osmesa, glfw); else EGL where libEGL loads
(Mesa's software EGL or a GPU driver's), else OSMesa where libOSMesa loads; else a one-line
ConfigError saying what to install. EGL comes first: Mesa's EGL renders on the CPU like OSMesa, uses
a GPU where there is one, and is what these machines have (libegl1 + libegl-mesa0).

dm_control tasks are drawn from their physics by `MujocoFrames`, a renderer of its own (an OpenGL
context, MuJoCo's scene and its offscreen buffer): dm_control's `physics.render` picks its backend once
per process when dm_control is imported (framework/envs/dmc.py imports it with MUJOCO_GL=disable, so
runs without videos probe no display), while a run here must be able to render in a process whose
earlier runs did not. Drawing reads the physics and draws no random numbers: a filmed episode is the
episode unfilmed. Gymnasium envs draw themselves (`render_mode="rgb_array"`); `backend_for_gymnasium`
gives their MuJoCo renderer the same backend as it starts.
"""
from __future__ import annotations

import ctypes.util
import os
from contextlib import contextmanager

import numpy as np

from framework.errors import ConfigError

BACKENDS = ("egl", "osmesa", "glfw")
INSTALL = ("install Mesa's EGL (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa "
           "(apt-get install libosmesa6), or set MUJOCO_GL to a backend that works here")
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}


def gl_backend() -> str:
    """The OpenGL backend frames are drawn with: MUJOCO_GL's where it names one, else the first of
    egl, osmesa whose library this machine has."""
    chosen = os.environ.get("MUJOCO_GL", "").lower().strip()
    if chosen in BACKENDS:
        return chosen
    for backend, library in _LIBRARIES.items():
        if ctypes.util.find_library(library):
            return backend
    raise ConfigError(f"video: no headless OpenGL library (libEGL, libOSMesa) found; {INSTALL}")


def _gl_context(width: int, height: int):
    backend = gl_backend()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        context = GLContext(width, height)
    except Exception as e:  # noqa: BLE001  (a missing library, no device, a PYOPENGL_PLATFORM clash: one line)
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ConfigError(f"video: cannot render with MUJOCO_GL={backend} ({first}); {INSTALL}") from None
    context.make_current()
    return context


@contextmanager
def backend_for_gymnasium():
    """Gymnasium's MuJoCo renderer reads MUJOCO_GL when it first draws: within this block MUJOCO_GL names
    the backend chosen here where it is unset or `disable` (dm_control's import, framework/envs/dmc.py),
    and is put back afterwards (the process's later imports of dm_control stay as they were)."""
    before = os.environ.get("MUJOCO_GL")
    if (before or "").lower().strip() in BACKENDS:
        yield
        return
    os.environ["MUJOCO_GL"] = gl_backend()
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MUJOCO_GL", None)
        else:
            os.environ["MUJOCO_GL"] = before


def camera_id(model, camera: str | int | None) -> int:
    """The camera to film with: `camera` by name or index; None picks the model's first camera that
    tracks a body's centre of mass (dm_control's side views), else its camera 0, else the free camera (-1)."""
    import mujoco

    if camera is None:
        modes = [int(m) for m in model.cam_mode]
        tracking = [i for i, m in enumerate(modes) if m == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM]
        return tracking[0] if tracking else (0 if model.ncam else -1)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    if isinstance(camera, int) and -1 <= camera < model.ncam:
        return camera
    if camera in names:
        return names.index(camera)
    raise ConfigError(f"video.camera {camera!r} is not a camera of this model; allowed: null (auto), -1 (free), "
                      f"{', '.join(n for n in names if n) or 'none named'} or an index below {model.ncam}")


class MujocoFrames:
    """RGB frames [height, width, 3] uint8 of a MuJoCo model's current state, from one camera."""

    def __init__(self, model, data, width: int, height: int, camera: str | int | None = None):
        import mujoco

        self._mujoco, self._model, self._data = mujoco, model, data
        self.camera = camera_id(model, camera)
        # The offscreen buffer must hold the frame; its size is a visual setting (no physics reads it).
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self._context = _gl_context(width, height)
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        if self.camera >= 0:
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._camera.fixedcamid = self.camera
        else:
            mujoco.mjv_defaultFreeCamera(model, self._camera)
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def frame(self) -> np.ndarray:
        mujoco = self._mujoco
        self._context.make_current()
        mujoco.mjv_updateScene(self._model, self._data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._mjr)
        return np.flipud(self._pixels).copy()  # OpenGL's rows run bottom-up

    def close(self) -> None:
        if self._context is not None:
            self._mjr.free()
            self._context.free()
            self._context = None
