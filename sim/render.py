"""Frames of the snake from MuJoCo's offscreen renderer, the camera following it.

Rendering needs an OpenGL context. On a machine without a display that is Mesa's software EGL:
``MUJOCO_GL=egl`` set before mujoco is first imported (mujoco reads it once), with Debian's
``libegl1`` and ``libgl1-mesa-dri`` installed (``make test-slow`` installs them); a 640 x 480 frame
then takes about 20-25 ms of a core. Without a context :class:`FrameRenderer` raises
:class:`RenderError` saying so.
"""

from __future__ import annotations

import mujoco
import numpy as np

MAX_WIDTH_PX, MAX_HEIGHT_PX = 1920, 1080
"""The largest frame (px): the model's offscreen buffer is enlarged to fit up to it."""
CAMERA_DISTANCE_M = 1.6
"""The following camera's distance from the body's centroid (m)."""
CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG = -120.0, -35.0
"""Its direction: behind and to the right of a snake heading along +x, looking down 35 deg."""


GHOST_RGBA = (0.55, 0.75, 1.0, 0.35)
"""A ghost's colour: pale blue, see-through."""


FRICTION_STOPS = ((-1.0, (235, 120, 30)), (0.0, (40, 110, 220)), (1.0, (150, 60, 190)))
"""The colour of a friction, by log10(friction): orange at 0.1 and below, blue at 1, purple at 10
(the dashboard's trail and patches, and a film's patches)."""


def friction_rgb(mu: np.ndarray | float) -> np.ndarray:
    """Colours (n, 3) uint8 for friction values ``mu`` (piecewise linear in log10 mu)."""
    x = np.log10(np.clip(np.atleast_1d(np.asarray(mu, dtype=float)), 1e-3, None))
    xs = [s[0] for s in FRICTION_STOPS]
    out = np.stack([np.interp(x, xs, [s[1][c] for s in FRICTION_STOPS]) for c in range(3)], axis=1)
    return out.astype(np.uint8)


class RenderError(RuntimeError):
    """No frame can be rendered here (no OpenGL context), or the size asked is out of range."""


def check_size(width_px: int, height_px: int) -> None:
    """Raise :class:`RenderError` unless 16 <= width <= MAX_WIDTH_PX and 16 <= height <= MAX_HEIGHT_PX."""
    for name, value, cap in (("width", width_px, MAX_WIDTH_PX), ("height", height_px, MAX_HEIGHT_PX)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 16 <= value <= cap:
            raise RenderError(f"{name}: an integer from 16 to {cap} px, got {value!r}")


class FrameRenderer:
    """RGB frames of ``model``'s scene, ``width_px`` x ``height_px``, from a camera that looks at a
    point given per frame (the body's centroid) from a fixed distance and direction."""

    def __init__(self, model: mujoco.MjModel, width_px: int = 640, height_px: int = 480) -> None:
        check_size(width_px, height_px)
        self.width_px, self.height_px = int(width_px), int(height_px)
        visual = model.vis.global_
        visual.offwidth = max(visual.offwidth, self.width_px)
        visual.offheight = max(visual.offheight, self.height_px)
        try:
            self._renderer = mujoco.Renderer(model, self.height_px, self.width_px)
        except Exception as exc:  # no display and no EGL: mujoco's own error says which library failed
            raise RenderError(
                "no OpenGL context to render with: without a display set MUJOCO_GL=egl before mujoco "
                f"is imported (Debian: apt-get install libegl1 libgl1-mesa-dri) ({exc})"
            ) from exc
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = CAMERA_DISTANCE_M
        self.camera.azimuth = CAMERA_AZIMUTH_DEG
        self.camera.elevation = CAMERA_ELEVATION_DEG
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()

    def frame(
        self,
        data: mujoco.MjData,
        lookat_xy: np.ndarray,
        extra: list[dict] | None = None,
        ghosts: list[tuple[mujoco.MjModel, mujoco.MjData]] | None = None,
    ) -> np.ndarray:
        """The scene of ``data`` now, the camera looking at ``lookat_xy`` (m) on the floor, with the
        ``extra`` decorations (each ``type`` "box" or "cylinder", ``size`` (MuJoCo's half-sizes, m),
        ``pos`` (x, y) on the floor (m), ``angle_deg`` about z, ``rgba``) and each ghost's bodies
        (another model and state, its kinematics computed) drawn translucent in :data:`GHOST_RGBA`:
        an array of shape (height, width, 3), uint8."""
        self.camera.lookat[:] = (float(lookat_xy[0]), float(lookat_xy[1]), 0.03)
        self._renderer.update_scene(data, camera=self.camera)
        scene = self._renderer.scene
        for model, ghost in ghosts or []:
            first = scene.ngeom
            mujoco.mjv_addGeoms(
                model, ghost, self._option, self._perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene
            )
            for i in range(first, scene.ngeom):
                scene.geoms[i].rgba[:] = GHOST_RGBA
        for geom in extra or []:
            if scene.ngeom >= scene.maxgeom:
                break
            kind = mujoco.mjtGeom.mjGEOM_BOX if geom["type"] == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
            size = np.zeros(3)
            size[: len(geom["size"])] = geom["size"]
            a = np.radians(geom.get("angle_deg", 0.0))
            mat = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
            pos = np.array([geom["pos"][0], geom["pos"][1], size[2]])  # resting on the floor
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                kind,
                size,
                pos,
                mat.ravel(),
                np.asarray(geom["rgba"], dtype=np.float32),
            )
            scene.geoms[scene.ngeom].emission = 0.5  # lit like a sign, not shaded like the floor
            scene.ngeom += 1
        return np.array(self._renderer.render(), dtype=np.uint8, copy=True)

    def close(self) -> None:
        """Free the renderer's context."""
        self._renderer.close()
