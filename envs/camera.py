"""A MuJoCo camera view of one field of a core (:class:`CameraRenderer`).

:class:`CameraRenderer` wraps :class:`mujoco.Renderer` for a perspective view of the MuJoCo
scene. On a machine without a display it needs ``MUJOCO_GL=egl`` (or ``osmesa``) in the
environment before Python first imports ``mujoco``. The fast top-down drawing is
:func:`envs.render.render_topdown`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from envs.render import field_extent, field_of

if TYPE_CHECKING:
    from envs.core import Core

__all__ = ["CameraRenderer"]

_FREE_CAMERAS = {"overview": -50.0, "top": -90.0}
"""Programmatic free cameras: name -> elevation in degrees (looking at the centre spot from
the -y side, x to the right)."""


class CameraRenderer:
    """A MuJoCo camera view of one field of a core through :class:`mujoco.Renderer`.

    ``camera`` is a camera named in the model, a camera id, or one of the free cameras
    configured here when the world has none: ``"overview"`` (from the -y touch line's side,
    50 degrees down, the whole field in view) and ``"top"`` (straight down). The core may
    rebuild its model on reset (domain randomisation); :meth:`render` follows it.

    The offscreen framebuffer of the core's model is enlarged if ``width`` x ``height``
    exceeds it (a visual-only setting). Visual geoms must not have been discarded
    (``PhysicsConfig.discard_visual``), or only the floor and the ball show.

    Args:
        core: the simulation core.
        width, height: image size in pixels.
        camera: which camera, see above.
        field: which field of the core.

    Raises:
        RuntimeError: no OpenGL context could be created (set ``MUJOCO_GL=egl``).
        ValueError: unknown camera.
    """

    def __init__(
        self,
        core: Core,
        width: int = 640,
        height: int = 480,
        camera: str | int = "overview",
        field: int = 0,
    ) -> None:
        self.core = core
        self.field = int(field)
        field_of(core, self.field)  # a bad field raises here
        self.width, self.height = int(width), int(height)
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive, got {width} x {height}")
        self.camera = camera
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None
        self._closed = False
        self._open()

    def _open(self) -> None:
        model = field_of(self.core, self.field)[0].model
        cam = self._camera(model)
        vis = model.vis.global_
        vis.offwidth = max(int(vis.offwidth), self.width)
        vis.offheight = max(int(vis.offheight), self.height)
        try:
            renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except Exception as err:  # glfw without a display, missing EGL / OSMesa libraries
            raise RuntimeError(
                "could not create an OpenGL context for MuJoCo's offscreen renderer "
                f"({type(err).__name__}: {err}). On a machine without a display set "
                "MUJOCO_GL=egl (or MUJOCO_GL=osmesa) in the environment before Python "
                "imports mujoco, e.g. `MUJOCO_GL=egl dragons render ...`."
            ) from err
        self._renderer, self._model, self._cam = renderer, model, cam

    def _camera(self, model: mujoco.MjModel) -> mujoco.MjvCamera | int | str:
        if isinstance(self.camera, int):
            if not 0 <= self.camera < model.ncam:
                raise ValueError(f"camera id {self.camera} out of range (ncam={model.ncam})")
            return self.camera
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) >= 0:
            return self.camera
        if self.camera not in _FREE_CAMERAS:
            named = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(
                f"unknown camera {self.camera!r}; the free cameras are {sorted(_FREE_CAMERAS)}"
                f", the model's named cameras {named}"
            )
        ex, ey = field_extent(field_of(self.core, self.field)[0].field_config)
        elevation = _FREE_CAMERAS[self.camera]
        tan_half = math.tan(math.radians(0.5 * float(model.vis.global_.fovy)))
        aspect = self.width / self.height
        # fit the field's width across and its depth (foreshortened by the tilt) up and down
        tilt = abs(math.sin(math.radians(elevation)))
        depth = ey * tilt + 0.1 * math.cos(math.radians(elevation))
        distance = 1.12 * max(ex / aspect, depth) / tan_half
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (0.0, 0.0, 0.0)
        cam.distance = distance
        cam.azimuth = 90.0
        cam.elevation = elevation
        return cam

    def render(self) -> NDArray[np.uint8]:
        """The current view as a ``(height, width, 3)`` uint8 RGB image (a new array).

        The scene comes from the field's ``MjData`` kinematics (``xpos``, ``xquat``), as
        left by the core's ``step`` or ``mujoco.mj_forward``; the data is not changed.
        """
        if self._closed:
            raise RuntimeError("CameraRenderer.render() called after close()")
        world, data = field_of(self.core, self.field)
        if world.model is not self._model:  # the core rebuilt its world
            self._release()
            self._open()
        assert self._renderer is not None
        self._renderer.update_scene(data, camera=self._cam)
        return self._renderer.render()

    def _release(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None

    def close(self) -> None:
        """Free the GL context; :meth:`render` raises afterwards. Safe to call twice."""
        self._release()
        self._closed = True

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass
