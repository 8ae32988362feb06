"""The live view's bounded histories: curves over the whole run, the head's trail in chunks."""

import numpy as np
import pytest

from snakecpg.server.live.history import DownsampledHistory, TrailBuffer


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
