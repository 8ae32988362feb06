"""The real `snakecpg` command with tiny budgets: run in this process (``snakecpg.server.cli.main``, the
``snakecpg`` fixture), and once as the installed entry point in a process of its own."""

import json
import subprocess
import sys
from pathlib import Path

import pytest


def test_the_installed_entry_point_runs():
    """The console script pip installed (``[project.scripts]``) starts and lists the commands."""
    script = Path(sys.executable).with_name("snakecpg")
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "usage: snakecpg" in out.stdout
    for command in ("train", "serve", "experiment", "reproduce", "sweep", "gait", "replay", "bench"):
        assert command in out.stdout, command


def test_train_writes_a_run_folder_and_prints_it(tmp_path, snakecpg):
    out = snakecpg(
        "train",
        "--duration",
        "3",
        "--seed",
        "2",
        "--friction-schedule",
        "0:1.0,1.5:0.1",
        "--runs-dir",
        str(tmp_path),
        "--no-plots",
        "--quiet",
    )
    assert out.returncode == 0, out.stderr
    run_dir = Path(out.stdout.strip().splitlines()[-1])
    assert run_dir.parent == tmp_path and run_dir.is_dir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["seed"] == 2 and summary["sim_time_s"] == pytest.approx(3.0)
    assert [p["friction"] for p in summary["phases"]] == [1.0, 0.1]
    assert not (run_dir / "weights.png").exists()


def test_train_with_toml_config_and_headings(tmp_path, snakecpg):
    cfg = tmp_path / "c.toml"
    cfg.write_text("duration_s = 1.0\n[learner]\nsigma = 0.06\n")
    out = snakecpg(
        "train",
        "--config",
        str(cfg),
        "--target-heading-deg",
        "30",
        "--initial-heading-deg",
        "10",
        "--runs-dir",
        str(tmp_path / "runs"),
        "--quiet",
    )
    assert out.returncode == 0, out.stderr
    run_dir = Path(out.stdout.strip().splitlines()[-1])
    doc = json.loads((run_dir / "config.json").read_text())["config"]
    assert doc["learner"]["sigma"] == 0.06 and doc["target_heading_deg"] == 30.0
    assert doc["initial_heading_deg"] == 10.0
    assert (run_dir / "weights.png").exists() and (run_dir / "trajectory.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--friction-schedule", "0:-1"], "friction_schedule[0]"),
        (["--friction-schedule", "0:1.0,oops"], "friction_schedule[1]"),
        (["--duration", "-3"], "duration_s"),
        (["--seed", "-1"], "seed"),
    ],
)
def test_bad_input_fails_before_simulating(tmp_path, snakecpg, args, message):
    out = snakecpg("train", *args, "--runs-dir", str(tmp_path), "--quiet")
    assert out.returncode == 2
    assert message in out.stderr
    assert not any(tmp_path.iterdir())  # nothing was started


def test_unknown_toml_key_is_named(tmp_path, snakecpg):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[learner]\nalpha = 3\n")
    out = snakecpg("train", "--config", str(cfg), "--runs-dir", str(tmp_path / "r"), "--quiet")
    assert out.returncode == 2 and "learner.alpha" in out.stderr


def test_non_finite_argument_is_rejected(tmp_path, snakecpg):
    out = snakecpg("train", "--duration", "nan", "--runs-dir", str(tmp_path))
    assert out.returncode == 2 and "finite" in out.stderr


def test_a_non_finite_adaptation_control_is_rejected_before_any_run(tmp_path, snakecpg):
    out = snakecpg("reproduce", "--seeds", "1", "--adaptation-w3", "0.1,inf", "--runs-dir", str(tmp_path))
    assert out.returncode == 2 and "--adaptation-w3" in out.stderr and "finite" in out.stderr
    assert not any(tmp_path.iterdir())


@pytest.mark.slow  # a real (short) benchmark: 4.5 s
def test_bench_json_has_the_documented_keys(snakecpg):
    out = snakecpg("bench", "--json", "--sim-seconds", "0.5", "--repeats", "1")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("physics_rtf", "cpg_rtf", "training_rtf", "training_over_physics"):
        assert result[key] > 0


def test_reproduce_prints_the_check_and_one_control_per_w3_on_the_runs_alone(monkeypatch, tmp_path, capsys):
    # A unit test of cmd_reproduce's bookkeeping: the runs and the frozen-policy evaluation are faked
    # (each is tested for real in tests/test_experiment_commands.py); each table must see the runs,
    # not the tables appended before it.
    import snakecpg.learning.experiments.reproduction as reproduction
    import snakecpg.server.cli
    import snakecpg.server.cli.commands

    phases = [
        {"friction": 1.0, "final_weights": [0.0, 0.001, -0.02]},
        {"friction": 0.1, "final_weights": [-0.001, 0.002, 0.03]},
    ]
    runs = [{"seed": s, "learning": True, "summary": {"phases": phases}} for s in (0, 1)]
    runs.append({"seed": 0, "learning": False, "summary": {"phases": phases}})
    seen = []

    def fake_evaluate(base, weights, friction, seed, settle_s, seconds):
        seen.append((list(weights), friction, seed))
        return {"mean_reward": weights[2] + weights[1], "heading_error_deg": 1.0}

    monkeypatch.setattr(snakecpg.server.cli.commands, "_alias_run", lambda *a: [dict(r) for r in runs])
    monkeypatch.setattr(reproduction, "evaluate_policy", fake_evaluate)
    monkeypatch.setattr(reproduction, "format_reproduction", lambda results: f"{len(results)} runs")
    out = tmp_path / "r.json"
    argv = ["reproduce", "--seeds", "2", "--jobs", "1", "--adaptation", "--adaptation-w3", "0,0.15"]
    assert snakecpg.server.cli.main([*argv, "--out", str(out), "--runs-dir", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("adapted policy earns more: ") == 3 and "3 runs" in printed
    assert "w3 set to +0," in printed and "w3 set to +0.15," in printed
    assert len(seen) == 12  # 3 tables x 2 learning runs x (before, after)
    assert [w[2] for w, _, _ in seen] == [-0.02, 0.03] * 2 + [0.0] * 4 + [0.15] * 4
    saved = json.loads(out.read_text())
    assert [sorted(k for k in r if k in ("adaptation", "adaptation_control")) for r in saved[3:]] == [
        ["adaptation"],
        ["adaptation_control"],
        ["adaptation_control"],
    ]
    assert [r.get("w3") for r in saved[4:]] == [0.0, 0.15]


def test_straddle_help_lists_its_flags_and_the_config_flags(snakecpg):
    out = snakecpg("straddle", "--help")
    assert out.returncode == 0, out.stderr
    for flag in ("--frictions MU,MU,...", "--angles A,A,...", "--jobs", "--json", "--system.muscle.k-m"):
        assert flag in out.stdout, flag


@pytest.mark.parametrize(
    "args, message",
    [
        (["--angles", "0,90"], "--angles: an angle must be in (-90, 90) deg, got 90"),
        (["--angles", "-95"], "--angles: an angle must be in (-90, 90) deg, got -95"),
        (["--angles", "0,nan"], "finite"),
        (["--frictions", "0.05,0"], "--frictions: friction must be in"),
        (["--system.muscle.k-m", "-1"], "system.muscle.k_m"),
    ],
)
def test_a_bad_straddle_value_exits_2_before_any_crossing(monkeypatch, snakecpg, args, message):
    import snakecpg.learning.studies.straddle as straddle

    def must_not_run(*a, **k):
        raise AssertionError("a crossing ran")

    monkeypatch.setattr(straddle, "crossing_push", must_not_run)
    out = snakecpg("straddle", *args, "--jobs", "1")
    assert out.returncode == 2 and message in out.stderr, out.stderr


def test_straddle_runs_every_friction_and_angle_with_the_config_given(monkeypatch, snakecpg):
    # A crossing is 25 s of a core (two 210 s crawls), so it is faked here; crossing_push itself runs
    # in tests/test_floor.py. What is checked: the grid, its order, and the config reaching each
    # crossing (and surviving the pickling the pool does).
    import pickle

    import snakecpg.learning.studies.straddle as straddle

    seen = []

    def fake_push(friction, angle_deg, cfg=None):
        seen.append((friction, angle_deg, pickle.loads(pickle.dumps(cfg))))
        return {
            "friction": friction,
            "angle_deg": angle_deg,
            "base": 1.0,
            "turned_deg": -1.0,
            "shift_m": 0.5,
            "seconds": None,
            "reference_seconds": 11.7,
            "straddle_s": 1.0,
            "max_straddle_turn_deg_s": 3.0,
        }

    monkeypatch.setattr(straddle, "crossing_push", fake_push)
    argv = [
        "straddle",
        "--frictions",
        "0.05,2",
        "--angles",
        "0,-30",
        "--jobs",
        "1",
        "--system.muscle.k-m",
        "0.4",
    ]
    out = snakecpg(*argv, "--json")
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["rows"]
    assert [(r["friction"], r["angle_deg"]) for r in rows] == [
        (0.05, 0.0),
        (0.05, -30.0),
        (2.0, 0.0),
        (2.0, -30.0),
    ]
    assert [(mu, a) for mu, a, _ in seen] == [(r["friction"], r["angle_deg"]) for r in rows]
    assert all(cfg.system.muscle.k_m == 0.4 for _, _, cfg in seen)
    table = snakecpg(*argv)
    assert (
        table.returncode == 0 and table.stdout.startswith("strip mu") and len(table.stdout.splitlines()) == 5
    )
