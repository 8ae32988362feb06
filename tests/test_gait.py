"""The open-loop gait scan (`snakecpg gait`): what it measures, its criteria, and its JSON.

The whole scan over the friction range is a command (README "Open-loop gait"); here one friction's
physics is checked, and the criteria logic on made-up rows."""

import json
import subprocess
import sys

import pytest

from learning.config import ExperimentConfig
from learning.gait import GaitRun, best_common_drive, gait_checks, gait_scan, grips_then_slips


def test_at_friction_0_1_the_snake_crawls_straight_and_turns_toward_the_stronger_drive():
    rows = gait_scan(
        ExperimentConfig(),
        [GaitRun(0.1, 0.5, 0.5), GaitRun(0.1, 0.6, 0.4), GaitRun(0.1, 0.4, 0.6)],
        seconds=20.0,
        settle_s=5.0,
        jobs=1,
    )
    straight, left, right = rows
    assert straight["speed_mps"] > 0.1 and abs(straight["turn_deg_s"]) <= 1.0
    assert left["turn_deg_s"] > 1.0 and right["turn_deg_s"] < -1.0  # counter-clockwise is left
    assert len(straight["joint_amplitude_rad"]) == 9 and min(straight["joint_amplitude_rad"]) > 0
    assert straight["sum_tau2"] > 0 and straight["lateral_slip"] > 0
    # The reward eq. (9) of the aligned crawl: its forward speed less the across speed and energy.
    assert straight["reward"] < straight["speed_mps"]


def row(mu, u_l, u_r, speed=0.5, turn=0.0, amp=0.2, qmax=0.5, reward=0.0):
    return {
        "friction": mu,
        "u_ln": u_l,
        "u_rn": u_r,
        "speed_mps": speed,
        "turn_deg_s": turn,
        "joint_amplitude_rad": [amp] * 9,
        "max_joint_rad": qmax,
        "reward": reward,
    }


def test_the_criteria_say_which_property_failed():
    good = [row(1.0, 0.5, 0.5), row(1.0, 0.55, 0.45, turn=2), row(1.0, 0.6, 0.4, turn=5)]
    good += [row(1.0, 0.45, 0.55, turn=-2), row(1.0, 0.4, 0.6, turn=-5)]
    assert all(gait_checks(good, 1.57)[1.0].values())
    bad = [dict(r) for r in good]
    bad[0]["turn_deg_s"] = 3.0  # spins with symmetric drive
    bad[2]["turn_deg_s"] = 1.0  # a larger difference turns less
    bad[3]["max_joint_rad"] = 1.56  # on the joint limit
    checks = gait_checks(bad, 1.57)[1.0]
    assert {k for k, ok in checks.items() if not ok} == {"straight", "more_turns_more", "off_the_limits"}
    weak = [row(0.7, 0.5, 0.5, amp=0.05, speed=0.05), row(2.0, 0.5, 0.5, amp=0.05)]
    assert (
        not gait_checks(weak, 1.57)[0.7]["wave_reaches_tail"] and not gait_checks(weak, 1.57)[0.7]["forward"]
    )
    assert gait_checks(weak, 1.57)[2.0]["wave_reaches_tail"]  # above friction 1 the wave may die out
    assert grips_then_slips([row(0.1, 0.5, 0.5, speed=0.7), row(1.0, 0.5, 0.5, speed=0.4)]) is False
    assert grips_then_slips(good) is None
    landscape = [row(0.1, u, u, reward=r) for u, r in ((0.4, 0.1), (0.5, 0.3), (0.6, 0.2))]
    assert best_common_drive(landscape) == {0.1: 0.5}


def test_gait_command_json_has_the_documented_fields():
    out = subprocess.run(
        [sys.executable, "-m", "server.cli", "gait", "--json", "--frictions", "0.3", "--differences", "0.2"]
        + ["--common", "0.4", "--seconds", "2", "--settle-s", "1", "--jobs", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    assert [(r["u_ln"], r["u_rn"]) for r in doc["rows"]] == [(0.5, 0.5), (0.6, 0.4), (0.4, 0.4)]
    for r in doc["rows"]:
        assert set(r) >= {
            "friction",
            "u_ln",
            "u_rn",
            "speed_mps",
            "turn_deg_s",
            "joint_amplitude_rad",
            "sum_tau2",
            "reward",
            "lateral_slip",
        }
        assert r["friction"] == 0.3 and len(r["joint_amplitude_rad"]) == 9


@pytest.mark.parametrize("frictions", ["0.3,11", "0,0.5", "nan"])
def test_gait_command_refuses_frictions_out_of_range(frictions):
    bad = subprocess.run(
        [sys.executable, "-m", "server.cli", "gait", "--frictions", frictions],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "--frictions" in bad.stderr
