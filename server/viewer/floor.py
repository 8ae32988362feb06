"""The floor's patches in the 3D view: thin, slightly transparent slabs just above the floor (boxes for
rectangles, cylinders for discs), coloured by friction with the trail's colour map
(:func:`~snakecpg.sim.render.friction_rgb`).

:func:`patch_shapes` says what each patch's node looks like (pure); :class:`FloorPatches` draws a
floor on one scene, the shared one (the live run's floor) or a browser's own (a run's floor at the
time its timeline shows), and redraws it only when the patches change. Each later patch lies a
little higher than the one before (the last added wins where they overlap, and is drawn on top);
every patch stays under the trail (2 mm) and the wheels' contact barely dips into it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import viser

from snakecpg.server.viewer.meshes import yaw_wxyz
from snakecpg.sim.floor import MAX_PATCHES
from snakecpg.sim.render import friction_rgb

LIVE_ROOT = "/floor_patches"
"""The live floor's nodes hang under this name (shared scene)."""
PATCH_TOP_Z_M = 0.001
"""Height of the first patch's top face above the floor (m)."""
PATCH_Z_STEP_M = 0.0008 / MAX_PATCHES
"""How much higher each later patch's top is (m): the 64th tops out under 1.8 mm, below the trail."""
PATCH_THICKNESS_M = 0.0008
"""Thickness of a patch's slab (m)."""
PATCH_OPACITY = 0.7
DISC_SEGMENTS = 48
"""Sides of a disc's cylinder."""


@dataclass(frozen=True)
class PatchShape:
    """One patch's node: a box (``dimensions`` x, y, z in m) or a cylinder (``radius_m``, height
    ``dimensions[2]``), centred at ``position`` (m), turned by ``wxyz``, of colour ``rgb``."""

    name: str
    kind: Literal["box", "cylinder"]
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    dimensions: tuple[float, float, float]
    radius_m: float
    rgb: tuple[int, int, int]


def patch_shapes(patches: list[dict[str, Any]], root: str = LIVE_ROOT) -> list[PatchShape]:
    """The nodes of ``patches`` (tables with ``id`` and :class:`snakecpg.sim.floor.Patch`'s fields, in the
    order added), one per patch, named ``{root}/p{id}``."""
    if not patches:
        return []
    colours = friction_rgb(np.array([float(p["friction"]) for p in patches]))
    out = []
    for order, (p, rgb) in enumerate(zip(patches, colours, strict=True)):
        z = PATCH_TOP_Z_M + order * PATCH_Z_STEP_M - PATCH_THICKNESS_M / 2
        position = (float(p["x_m"]), float(p["y_m"]), z)
        colour = (int(rgb[0]), int(rgb[1]), int(rgb[2]))
        name = f"{root}/p{int(p['id'])}"
        if p["shape"] == "disc":
            out.append(
                PatchShape(
                    name=name,
                    kind="cylinder",
                    position=position,
                    wxyz=(1.0, 0.0, 0.0, 0.0),
                    dimensions=(2 * float(p["radius_m"]), 2 * float(p["radius_m"]), PATCH_THICKNESS_M),
                    radius_m=float(p["radius_m"]),
                    rgb=colour,
                )
            )
        else:
            wxyz = yaw_wxyz(math.radians(float(p.get("angle_deg", 0.0))))
            out.append(
                PatchShape(
                    name=name,
                    kind="box",
                    position=position,
                    wxyz=(float(wxyz[0]), float(wxyz[1]), float(wxyz[2]), float(wxyz[3])),
                    dimensions=(float(p["size_x_m"]), float(p["size_y_m"]), PATCH_THICKNESS_M),
                    radius_m=0.0,
                    rgb=colour,
                )
            )
    return out


class FloorPatches:
    """The patches of one floor on ``target``'s scene (a :class:`viser.ViserServer`: shared; a
    :class:`viser.ClientHandle`: that browser's own), under ``root``."""

    def __init__(self, target: viser.ViserServer | viser.ClientHandle, root: str = LIVE_ROOT) -> None:
        self.target = target
        self.root = root
        self._shown: list[dict[str, Any]] = []
        self._nodes: dict[str, Any] = {}
        self.redraws = 0
        """How many times the patches were drawn anew."""

    @property
    def nodes(self) -> dict[str, Any]:
        """The scene handles on show, by node name (a copy)."""
        return dict(self._nodes)

    @property
    def shown(self) -> list[dict[str, Any]]:
        """The patches on show (as given to :meth:`show`)."""
        return list(self._shown)

    def show(self, patches: list[dict[str, Any]]) -> bool:
        """Draw ``patches`` (see :func:`patch_shapes`) in place of those on show, unless they are the
        same; True if it drew."""
        if patches == self._shown:
            return False
        scene = self.target.scene
        shapes = patch_shapes(patches, self.root)
        with self.target.atomic():  # the old set goes and the new one comes in one update
            self._remove_nodes()
            for s in shapes:
                if s.kind == "cylinder":
                    node = scene.add_cylinder(
                        s.name,
                        radius=s.radius_m,
                        height=s.dimensions[2],
                        color=s.rgb,
                        radial_segments=DISC_SEGMENTS,
                        opacity=PATCH_OPACITY,
                        cast_shadow=False,
                        receive_shadow=False,
                        position=s.position,
                        wxyz=s.wxyz,
                    )
                else:
                    node = scene.add_box(
                        s.name,
                        color=s.rgb,
                        dimensions=s.dimensions,
                        opacity=PATCH_OPACITY,
                        cast_shadow=False,
                        receive_shadow=False,
                        position=s.position,
                        wxyz=s.wxyz,
                    )
                self._nodes[s.name] = node
        self._shown = [dict(p) for p in patches]
        self.redraws += 1
        return True

    def remove(self) -> None:
        """Take every patch node away (the floor looks uniform)."""
        self._remove_nodes()
        self._shown = []

    def _remove_nodes(self) -> None:
        for node in self._nodes.values():
            node.remove()
        self._nodes.clear()
