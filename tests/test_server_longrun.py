"""Long run: a full 3000 s paper run served at max speed with a viewer connected (about two minutes).
Every metrics row is present and the server's memory stays flat after warm-up."""

import pytest

from snakecpg.server.tools.longrun import run_long

pytestmark = pytest.mark.slow  # about two minutes: make test-slow


def test_full_paper_run_served_with_a_viewer_keeps_every_row_and_flat_memory():
    result = run_long(sample_s=5.0)
    assert result["state"] == "finished" and result["sim_time_s"] == 3000.0
    assert result["rows"] == result["rows_expected"] == 30000
    assert result["viewer_frames"] > 0 and result["viewer_max_gap_s"] < 5.0  # fed throughout
    # While training (after 300 sim s of warm-up, before the end-of-run plots): measured +2.4 MB.
    training = [rss for _, sim, rss in result["samples_wall_sim_rss"] if 300.0 <= sim < 2990.0]
    assert len(training) >= 5
    assert max(training) - min(training) < 30.0, training
