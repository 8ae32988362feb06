"""Pure helpers of the dashboard: bounded histories, trail chunks, scene geometry."""

import math

import numpy as np
import pytest

from server.history import DownsampledHistory, TrailBuffer
from server.scene import bar_mesh, capsule_mesh, friction_rgb, mn_bar_layout, wheel_mesh
from server.worker import _nlerp, _window_rate, link_centres
from sim.model import SnakeModelConfig


def test_history_stays_bounded_and_spans_the_whole_run():
    h = DownsampledHistory(2, max_points=100)
    for i in range(30000):
        h.append((i * 0.1, float(i)))
    t, v = h.columns()
    assert len(h) <= 100 and len(t) <= 101
    assert t[0] == 0.0 and t[-1] == pytest.approx(2999.9)  # the latest row is always there
    assert np.all(np.diff(t) > 0)
    gaps = np.diff(t[:-1])
    assert gaps.max() == pytest.approx(gaps.min())  # evenly spaced


def test_history_short_run_keeps_every_row_and_clears():
    h = DownsampledHistory(1, max_points=8)
    for i in range(5):
        h.append((float(i),))
    assert list(h.columns()[0]) == [0, 1, 2, 3, 4]
    h.clear()
    assert len(h) == 0 and h.columns()[0].size == 0
    with pytest.raises(ValueError):
        DownsampledHistory(1, max_points=5)


def test_trail_spacing_chunks_and_bound():
    trail = TrailBuffer(spacing_m=0.05, chunk_size=10, max_chunks=3)
    assert trail.append(0.0, 0.0, 1.0)  # the first point is always kept
    assert trail.append(0.01, 0.0, 1.0) is False  # closer than the spacing
    for i in range(1, 100):
        trail.append(i * 0.06, 0.0, 0.1 if i > 50 else 1.0)
    assert trail.n_chunks == 3
    assert trail.first_chunk_index > 0
    chunks = [trail.chunk(i) for i in range(trail.first_chunk_index, trail.last_chunk_index + 1)]
    for a, b in zip(chunks, chunks[1:], strict=False):
        np.testing.assert_array_equal(a[-1], b[0])  # no gap between chunks
    assert chunks[-1][-1, 2] == 0.1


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


def test_link_centres_from_body_poses():
    model = SnakeModelConfig()
    yaw = math.radians(30)
    pos = np.array([[1.0, 2.0, 0.025]])
    wxyz = np.array([[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]])
    c = link_centres(pos, wxyz, model)
    np.testing.assert_allclose(c[0], [1.0 - 0.05 * math.cos(yaw), 2.0 - 0.05 * math.sin(yaw)])


def test_nlerp_takes_the_short_way_and_is_unit():
    q0 = np.array([[1.0, 0, 0, 0]])
    q1 = -np.array([[math.cos(0.1), 0, 0, math.sin(0.1)]])  # the same rotation, other sign
    q = _nlerp(q0, q1, 0.5)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert q[0, 0] > 0.99


def test_window_rate():
    assert _window_rate([], 10.0) == 0.0
    samples = [(9.0 + 0.1 * i, 10.0 + 1.0 * i) for i in range(11)]
    assert _window_rate(samples, 10.0) == pytest.approx(10.0)
    assert _window_rate(samples, 20.0) == 0.0  # nothing recent: stopped
