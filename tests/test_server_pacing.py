"""Pacing against the wall clock and the real-time factor."""

import pytest

from snakecpg.server.live.pacing import MAX_LAG_S, Pacer, RateMeter, speed_label, window_rate


def testwindow_rate():
    assert window_rate([], 10.0) == 0.0
    samples = [(9.0 + 0.1 * i, 10.0 + 1.0 * i) for i in range(11)]
    assert window_rate(samples, 10.0) == pytest.approx(10.0)
    assert window_rate(samples, 20.0) == 0.0  # nothing recent: stopped


def test_pacer_spaces_steps_at_the_speed_and_does_not_race_after_a_stall():
    pacer = Pacer(speed=10.0)
    pacer.reanchor(now=100.0, sim_time_s=0.0)
    assert pacer.wait_s(100.0, 0.0) == 0.0
    assert pacer.wait_s(100.0, 1.0) == pytest.approx(0.1)  # 1 sim s at x10: 0.1 s later
    assert pacer.wait_s(100.05, 1.0) == pytest.approx(0.05)
    # Far behind its schedule (a stall): due at once, and the schedule restarts from now.
    assert pacer.wait_s(100.0 + 0.1 + MAX_LAG_S + 0.5, 1.0) == 0.0
    assert pacer.wait_s(100.0 + 0.1 + MAX_LAG_S + 0.5, 1.1) == pytest.approx(0.01)
    pacer.set_speed(None, now=200.0, sim_time_s=5.0)
    assert pacer.wait_s(200.0, 1e6) == 0.0 and pacer.label == "max"
    assert pacer.wall_per_step_s(0.1) == 0.0
    assert speed_label(2.5) == "x2.5" and Pacer(1.0).wall_per_step_s(0.1) == pytest.approx(0.1)


def test_rate_meter():
    meter = RateMeter()
    for i in range(11):
        meter.add(9.0 + 0.1 * i, 10.0 + 1.0 * i)
    assert meter.rate(10.0) == pytest.approx(10.0)
    meter.clear()
    assert meter.rate(10.0) == 0.0
