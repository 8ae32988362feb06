"""The experiment commands' pieces: success rates with Wilson intervals, steering conditions, the
steering grid and the frozen-policy evaluation behind the adaptation check (tiny budgets here; the
real experiments are commands, README "Results")."""

import json
import subprocess
import sys

import pytest

from learning.config import ExperimentConfig, from_dict
from learning.sweep import (
    adaptation,
    evaluate_policy,
    format_adaptation,
    parse_condition,
    rate_text,
    wilson_interval,
)


def test_wilson_interval():
    # 11 of 12 (by hand): centre (p + z^2/2n) / (1 + z^2/n) = 0.8157, half-width 0.1695.
    lo, hi = wilson_interval(11, 12)
    assert lo == pytest.approx(0.646, abs=1e-3) and hi == pytest.approx(0.985, abs=1e-3)
    assert wilson_interval(0, 5)[0] == 0.0 and wilson_interval(5, 5)[1] == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert rate_text(38, 40) == "38/40 (95% CI 0.83-0.99)"


def test_conditions():
    assert parse_condition("mu0.5").first_friction == 0.5 and parse_condition("mu0.5").second_friction is None
    switch = parse_condition("switch1.0to0.3")
    assert (switch.first_friction, switch.second_friction) == (1.0, 0.3)
    for bad in ("mu", "mu11", "mu0", "switch1to", "friction0.5"):
        with pytest.raises(ValueError):
            parse_condition(bad)


def test_a_frozen_policy_is_evaluated_without_learning():
    base = from_dict(ExperimentConfig, {"duration_s": 10.0})
    steer = [0.01, -0.01, 0.0]  # a right-handed controller: it turns the snake away from the target
    frozen = evaluate_policy(base, steer, friction=0.1, seed=0, settle_s=1.0, seconds=4.0)
    again = evaluate_policy(base, steer, friction=0.1, seed=0, settle_s=1.0, seconds=4.0)
    assert frozen == again  # deterministic: same seed, no learning
    assert set(frozen) == {"mean_reward", "heading_error_deg"}
    zero = evaluate_policy(base, [0.0, 0.0, 0.0], friction=0.1, seed=0, settle_s=1.0, seconds=4.0)
    assert zero != frozen


def test_sweep_grid_command(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "server.cli", "sweep", "--frictions", "0.2,1.0", "--offsets", "30,-30"]
        + ["--seeds", "1", "--run-duration", "4", "--jobs", "1", "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    results = json.loads((tmp_path / "r.json").read_text())
    assert [(r["condition"], r["offset_deg"]) for r in results] == [
        ("mu0.2", 30.0),
        ("mu0.2", -30.0),
        ("mu1", 30.0),
        ("mu1", -30.0),
    ]
    for r in results:
        assert r["summary"]["phases"][0]["friction"] in (0.2, 1.0)
        assert r["max_heading_error_deg_last200"] >= r["heading_error_deg_last200"]
        assert r["strict_success"] in (True, False)
    assert "mu0.2            success" in out.stdout and "95% CI" in out.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "server.cli", "sweep", "--conditions", "mu0.5,bogus"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "bogus" in bad.stderr


def test_adaptation_pairs_the_policy_before_the_change_with_the_final_one():
    base = from_dict(ExperimentConfig, {"duration_s": 10.0})
    phases = [
        {"friction": 1.0, "final_weights": [0.0, 0.0, 0.0]},
        {"friction": 0.1, "final_weights": [0.01, -0.01, 0.0]},
    ]
    results = [{"seed": 0, "learning": True, "summary": {"phases": phases}}, {"seed": 0, "learning": False}]
    (row,) = adaptation(base, results, jobs=1, settle_s=1.0, seconds=3.0)
    assert row["friction"] == 0.1 and row["weights_before"] == [0.0, 0.0, 0.0]
    assert row["before"] == evaluate_policy(base, [0.0, 0.0, 0.0], 0.1, 0, 1.0, 3.0)
    assert row["adapted_earns_more"] == (row["after"]["mean_reward"] > row["before"]["mean_reward"])
    assert "adapted policy earns more: " in format_adaptation([row])
