"""Meshes and colours of the 3D view: pure functions of the model's dimensions (numpy only).

Link capsules, prism wheels (few sides, so their spin shows), unit boxes for the motoneuron bars,
the bars' layout along the body and yaw quaternions (the colour of a friction, for the trail and the
patches, is :func:`snakecpg.sim.render.friction_rgb`, which films share).
"""

from __future__ import annotations

import math

import numpy as np

from snakecpg.sim.model import SnakeModelConfig

MN_BAR_OFFSET_M = 0.05
"""Distance of the motoneuron bars from the body axis (outside the wheels)."""
MN_BAR_HEIGHT_M = 0.06
"""Bar height for an MN output of 1."""
MN_BAR_DEPTH_M = 0.012
"""Bar size across the body."""

LINK_RGB = (214, 124, 44)
HEAD_RGB = (190, 40, 40)
WHEEL_RGB = (45, 45, 50)
LEFT_RGB = np.array([200, 40, 120])
"""Left motoneuron bars: magenta."""
RIGHT_RGB = np.array([20, 150, 160])
"""Right motoneuron bars: teal."""
TARGET_RGB = (40, 160, 70)


def capsule_mesh(length: float, radius: float, n_around: int = 16, n_cap: int = 5) -> tuple:
    """A capsule from x = -length to x = 0 (a link in its body frame): vertices (V, 3), faces (F, 3)."""
    rings = []
    # Rings from the rear pole (x = -length - radius) to the front pole (x = radius).
    for i in range(n_cap + 1):
        a = math.pi / 2 * (1 - i / n_cap)
        rings.append((-length - radius * math.sin(a), radius * math.cos(a)))
    for i in range(n_cap + 1):
        a = math.pi / 2 * i / n_cap
        rings.append((radius * math.sin(a), radius * math.cos(a)))
    theta = np.linspace(0, 2 * math.pi, n_around, endpoint=False)
    verts = []
    for x, r in rings:
        for t in theta:
            verts.append((x, r * math.cos(t), r * math.sin(t)))
    faces = []
    n = n_around
    for ring in range(len(rings) - 1):
        for j in range(n):
            a = ring * n + j
            b = ring * n + (j + 1) % n
            c = (ring + 1) * n + j
            d = (ring + 1) * n + (j + 1) % n
            faces.append((a, c, b))
            faces.append((b, c, d))
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def wheel_mesh(radius: float, width: float, n_sides: int = 10) -> tuple:
    """A wheel: a prism with ``n_sides`` sides about the y axis (few sides, so its spin shows)."""
    theta = np.linspace(0, 2 * math.pi, n_sides, endpoint=False)
    verts = [(0.0, -width / 2, 0.0), (0.0, width / 2, 0.0)]
    for y in (-width / 2, width / 2):
        for t in theta:
            verts.append((radius * math.cos(t), y, radius * math.sin(t)))
    faces = []
    for j in range(n_sides):
        k = (j + 1) % n_sides
        a, b = 2 + j, 2 + k
        c, d = 2 + n_sides + j, 2 + n_sides + k
        faces.append((0, a, b))
        faces.append((1, d, c))
        faces.append((a, c, b))
        faces.append((b, c, d))
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def bar_mesh() -> tuple:
    """A unit box standing on the floor: x, y in [-0.5, 0.5], z in [0, 1]."""
    verts = np.array(
        [(x, y, z) for z in (0.0, 1.0) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], dtype=np.float32
    )
    faces = np.array(
        [
            (0, 2, 1), (1, 2, 3),  # bottom
            (4, 5, 6), (5, 7, 6),  # top
            (0, 1, 4), (1, 5, 4),  # -y
            (2, 6, 3), (3, 6, 7),  # +y
            (0, 4, 2), (2, 4, 6),  # -x
            (1, 3, 5), (3, 7, 5),  # +x
        ],
        dtype=np.uint32,
    )  # fmt: skip
    return verts, faces


def yaw_wxyz(yaw_rad: float) -> np.ndarray:
    """The quaternion (w, x, y, z) of a rotation by ``yaw_rad`` about +z."""
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a b`` of quaternions (w, x, y, z), row by row (arrays (n, 4) or (4,))."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def wheel_mesh_tilts(model: SnakeModelConfig) -> np.ndarray:
    """Per wheel (left, right per link, head first), the rotation (w, x, y, z) from its body's frame
    to its mesh's: identity for "capsule" wheels; for "cambered" ones the camber about the rolling
    direction, so the drawn wheel lies along the axle it spins about (outer end up on both sides)."""
    n = 2 * model.n_links
    if model.wheel_model == "capsule":
        return np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    half = math.radians(model.wheel_camber_deg) / 2
    left = [math.cos(half), math.sin(half), 0.0, 0.0]  # +camber about +x lifts the +y end
    right = [math.cos(half), -math.sin(half), 0.0, 0.0]
    return np.array([left, right] * model.n_links)


def mn_bar_layout(n_segments: int, model: SnakeModelConfig) -> tuple[np.ndarray, np.ndarray]:
    """For each of the 2 n bars (left bars then right bars): its link index and its offset (x, y) in
    that link's frame. Segment k (head first) sits at arc length (k + 0.5) / n of the body."""
    body = model.n_links * model.link_length_m
    arc = (np.arange(n_segments) + 0.5) / n_segments * body
    link = np.minimum((arc // model.link_length_m).astype(int), model.n_links - 1)
    local_x = -(arc - link * model.link_length_m)
    links = np.concatenate((link, link))
    offsets = np.stack(
        (
            np.concatenate((local_x, local_x)),
            np.concatenate((np.full(n_segments, MN_BAR_OFFSET_M), np.full(n_segments, -MN_BAR_OFFSET_M))),
        ),
        axis=1,
    )
    return links, offsets


def mn_bar_state(
    link_pos: np.ndarray,
    link_wxyz: np.ndarray,
    mn: np.ndarray,
    bar_links: np.ndarray,
    bar_offsets: np.ndarray,
    bar_width_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions (2n, 3), orientations (2n, 4), scales (2n, 3) and colours (2n, 3) uint8 of the
    motoneuron bars (left bars then right) for links at ``link_pos`` / ``link_wxyz`` and MN outputs
    ``mn`` (n, 2); ``bar_links``, ``bar_offsets`` from :func:`mn_bar_layout`. Taller and darker is
    more active."""
    w, z = link_wxyz[:, 0], link_wxyz[:, 3]
    yaw = 2 * np.arctan2(z, w)
    yaw_b = yaw[bar_links]
    c, s = np.cos(yaw_b), np.sin(yaw_b)
    ox, oy = bar_offsets[:, 0], bar_offsets[:, 1]
    base = link_pos[bar_links]
    positions = np.stack(
        (base[:, 0] + c * ox - s * oy, base[:, 1] + s * ox + c * oy, np.zeros_like(c)), axis=1
    )
    wxyzs = np.stack((np.cos(yaw_b / 2), np.zeros_like(c), np.zeros_like(c), np.sin(yaw_b / 2)), axis=1)
    values = np.clip(np.concatenate((mn[:, 0], mn[:, 1])), 0.0, 1.5)
    nb = len(values)
    scales = np.empty((nb, 3))
    scales[:, 0] = bar_width_m
    scales[:, 1] = MN_BAR_DEPTH_M
    scales[:, 2] = 0.002 + MN_BAR_HEIGHT_M * values
    k = len(mn)
    shade = (0.25 + 0.75 * np.clip(values, 0, 1))[:, None]
    base_rgb = np.concatenate((np.tile(LEFT_RGB, (k, 1)), np.tile(RIGHT_RGB, (k, 1))))
    colors = (255 - shade * (255 - base_rgb)).astype(np.uint8)
    return positions, wxyzs, scales, colors
