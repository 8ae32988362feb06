"""The 3D view's meshes and colours (pure functions)."""

import numpy as np
import pytest

from snakecpg.server.viewer.meshes import (
    bar_mesh,
    capsule_mesh,
    mn_bar_layout,
    mn_bar_state,
    wheel_mesh,
)
from snakecpg.sim.model import SnakeModelConfig
from snakecpg.sim.render import friction_rgb


def test_friction_colours_distinguish_the_paper_phases():
    high, low, very_low = friction_rgb([1.0, 0.1, 0.01])
    assert tuple(high) != tuple(low)
    assert tuple(low) == tuple(very_low)  # clamped at 0.1
    assert high[2] > high[0] and low[0] > low[2]  # blue-ish vs orange-ish


def test_meshes_are_well_formed():
    for verts, faces in (capsule_mesh(0.1, 0.015), wheel_mesh(0.025, 0.012), bar_mesh()):
        assert verts.ndim == 2 and verts.shape[1] == 3
        assert faces.min() >= 0 and faces.max() < len(verts)
    verts, _ = capsule_mesh(0.1, 0.015)
    assert verts[:, 0].min() == pytest.approx(-0.115) and verts[:, 0].max() == pytest.approx(0.015)


def test_mn_bars_cover_the_body_head_first():
    model = SnakeModelConfig()
    links, offsets = mn_bar_layout(100, model)
    assert links.shape == (200,) and offsets.shape == (200, 2)
    assert links[0] == 0 and links[99] == 9 and links[100] == 0
    assert np.all(offsets[:100, 1] > 0) and np.all(offsets[100:, 1] < 0)  # left then right
    assert np.all((offsets[:, 0] <= 0) & (offsets[:, 0] >= -model.link_length_m))


def test_mn_bars_stand_beside_their_links_and_grow_with_activity():
    model = SnakeModelConfig()
    links, offsets = mn_bar_layout(100, model)
    n = model.n_links
    link_pos = np.column_stack((-model.link_length_m * np.arange(n), np.zeros(n), np.zeros(n)))
    link_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))  # a straight body along +x
    mn = np.zeros((100, 2))
    mn[:, 0] = np.linspace(0, 1, 100)  # left activity rising towards the tail, right silent
    pos, wxyz, scales, colours = mn_bar_state(link_pos, link_wxyz, mn, links, offsets, 0.008)
    assert pos.shape == (200, 3) and wxyz.shape == (200, 4) and colours.dtype == np.uint8
    assert np.all(pos[:100, 1] > 0) and np.all(pos[100:, 1] < 0)  # left bars on the left
    assert np.all(np.diff(pos[:100, 0]) < 0)  # head first, along the body
    assert np.all(np.diff(scales[:100, 2]) > 0)  # taller with more activity
    assert np.allclose(scales[100:, 2], scales[100, 2])  # silent side: all at the minimum
    assert colours[99].sum() < colours[0].sum()  # darker with more activity


@pytest.mark.parametrize("wheels", ["cambered", "capsule"])
def test_a_drawn_wheel_lies_along_the_axle_it_spins_about(wheels):
    """The wheel mesh (a prism about its y axis) is drawn with the body's orientation times
    ``wheel_mesh_tilts``: its axis is the wheel hinge's at every spin angle (no wobble), both sides."""
    import mujoco

    from snakecpg.server.viewer.meshes import quat_mul, wheel_mesh_tilts
    from snakecpg.sim.model import build_mjcf

    cfg = SnakeModelConfig(wheel_model=wheels)
    model = mujoco.MjModel.from_xml_string(build_mjcf(cfg))
    data = mujoco.MjData(model)
    data.qpos[3] = 0.7  # heading
    tilts = wheel_mesh_tilts(cfg)
    for k, name in enumerate(["wheel_4_left", "wheel_4_right"]):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        for angle in (0.0, 1.0, 2.5):
            data.qpos[model.jnt_qposadr[joint]] = angle
            mujoco.mj_kinematics(model, data)
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, quat_mul(data.xquat[body], tilts[8 + k]))
            mesh_axis = rot.reshape(3, 3)[:, 1]
            assert abs(abs(np.dot(mesh_axis, data.xaxis[joint])) - 1.0) < 1e-9, (name, angle)
