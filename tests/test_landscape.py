"""``snakecpg landscape``: the frozen reward over w3 across the drive band, best in band and regret
(short frozen runs here; the command's defaults are 7 points of 350 s)."""

import json

import numpy as np
import pytest

from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.run.trainer import train
from snakecpg.learning.studies.landscape import Policy, landscape, policy_from_run, w3_band, w3_grid
from snakecpg.learning.studies.landscape_seeds import format_seed_summaries, seed_summaries, t_interval

SHORT = {"points": 3, "settle_s": 5.0, "seconds": 20.0, "jobs": 1}


def test_the_grid_spans_the_whole_drive_band_ends_included():
    cfg = RunConfig()
    lo, hi = w3_band(cfg)
    assert (lo, hi) == pytest.approx((cfg.learner.drive_min - 0.5, cfg.learner.drive_max - 0.5))
    grid = w3_grid(cfg, 7)
    assert len(grid) == 7 and grid[0] == pytest.approx(lo) and grid[-1] == pytest.approx(hi)
    assert all(b > a for a, b in zip(grid, grid[1:], strict=False))
    with pytest.raises(ConfigError, match="points"):
        w3_grid(cfg, 1)


def test_at_friction_1_the_top_of_the_band_pays_and_regret_is_measured_against_it():
    # Measured closed loop on the ideal plant (docs/results.md): at friction 1 the reward rises with w3
    # to the band's top (+0.92 at +0.15 against +0.68 at 0 over 300 s; the bottom crawls slowly, about
    # -0.3 to 0). (The faithful plant's best at 1 is inside its band, +0.31 of [-0.15, +0.4], by a
    # margin that short runs do not resolve.)
    from snakecpg.learning.config.presets import with_plant

    ideal = with_plant(RunConfig(), "ideal")
    result = landscape(ideal, Policy((-0.01, 0.01, 0.0), seed=1), 1.0, **SHORT)
    rewards = [row["mean_reward"] for row in result["rows"]]
    assert [row["w3"] for row in result["rows"]] == pytest.approx([-0.15, 0.0, 0.15])
    assert rewards[2] > rewards[1] + 0.1 > rewards[0] + 0.2
    assert result["best_w3"] == pytest.approx(0.15) and result["best_in_band"] == max(rewards)
    # The policy's own w3 is a grid point here: its frozen run is that row's, bit for bit (same seed).
    assert result["own_reward"] == rewards[1]
    assert result["regret"] == pytest.approx(rewards[2] - rewards[1]) and result["regret"] > 0.1
    # Normalised by the band's range: the policy in the middle of a rising landscape is between the
    # best (0) and the worst (1), here the bottom of the band.
    assert result["worst_w3"] == pytest.approx(-0.15) and result["worst_in_band"] == min(rewards)
    assert result["normalised_regret"] == pytest.approx((rewards[2] - rewards[1]) / (rewards[2] - rewards[0]))
    assert 0 < result["normalised_regret"] < 1


def test_a_runs_policy_is_its_weights_friction_and_seed_at_a_time(tmp_path):
    cfg = RunConfig(duration_s=3.0, seed=4, friction_schedule=((0.0, 1.0), (1.5, 0.1)))
    trainer, _ = train(cfg, runs_dir=tmp_path, plots=False)
    run_cfg, policy = policy_from_run(trainer.plant.run_dir, 1.0)
    assert run_cfg.seed == policy.seed == 4 and policy.t_s == pytest.approx(1.0)
    assert policy.friction == 1.0
    _, last = policy_from_run(trainer.plant.run_dir)
    assert last.t_s == pytest.approx(3.0) and last.friction == 0.1
    assert last.weights == pytest.approx(tuple(trainer.agent.weights), abs=1e-12)
    with pytest.raises(ConfigError, match="first row"):
        policy_from_run(trainer.plant.run_dir, 0.0)
    with pytest.raises(ConfigError, match="not a readable run folder"):
        policy_from_run(tmp_path / "nothing-here")


def test_the_command_answers_in_json_and_refuses_bad_input_clearly(tmp_path, snakecpg):
    cfg = RunConfig(duration_s=2.0, seed=3)
    trainer, _ = train(cfg, runs_dir=tmp_path, plots=False)
    short = ["--points", "2", "--settle-s", "1", "--seconds", "2", "--jobs", "1"]
    out = snakecpg("landscape", "--run", str(trainer.plant.run_dir), "--at", "1", *short, "--json")
    assert out.returncode == 0, out.stderr
    (result,) = json.loads(out.stdout)["landscapes"]
    assert result["seed"] == 3 and result["friction"] == 1.0 and result["at_s"] == pytest.approx(1.0)
    assert len(result["rows"]) == 2 and result["regret"] == pytest.approx(
        result["best_in_band"] - result["own_reward"]
    )
    out = snakecpg("landscape", "--at", "5", *short)
    assert out.returncode == 2 and "--at: needs --run" in out.stderr
    out = snakecpg("landscape", "--frictions", "0", *short)
    assert out.returncode == 2 and "--frictions" in out.stderr
    out = snakecpg("landscape", "--points", "1", "--frictions", "1")
    assert out.returncode == 2 and "points" in out.stderr


def test_the_pages_best_w3_interpolates_the_shipped_table_in_log_friction():
    from snakecpg.learning.studies.tables import TABLE_FRICTIONS, best_w3_at, shipped_table

    for plant in ("ideal", "faithful"):
        table = shipped_table(plant)
        assert table["plant"] == plant and table["frictions"] == list(TABLE_FRICTIONS)
        assert len(table["best_w3"]) == len(table["best_w3_interval"]) == len(TABLE_FRICTIONS)
    made_up = {"frictions": [0.1, 1.0], "best_w3": [0.0, 0.1]}
    at = best_w3_at([0.01, 0.1, 10**-0.5, 1.0, 5.0], "ideal", made_up)
    assert at == pytest.approx([0.0, 0.0, 0.05, 0.1, 0.1])  # halfway in log friction; held at the ends


def test_a_run_is_shown_its_plants_table():
    from snakecpg.learning.config.presets import with_plant
    from snakecpg.learning.studies.tables import best_w3_at, shipped_table, table_plant

    assert table_plant(with_plant(RunConfig(), "faithful")) == "faithful"
    assert table_plant(RunConfig()) == "ideal"  # the default plant
    for plant in ("ideal", "faithful"):
        table = shipped_table(plant)
        lo, hi = with_plant(RunConfig(), plant).learner.w3_band
        assert all(lo - 1e-9 <= w <= hi + 1e-9 for w in table["best_w3"])
        for (a, b), best in zip(table["best_w3_interval"], table["best_w3"], strict=True):
            assert a <= best <= b
        assert best_w3_at(table["frictions"], plant) == pytest.approx(table["best_w3"])
    assert best_w3_at([1.0], "faithful")[0] != best_w3_at([1.0], "ideal")[0]


def test_the_drive_rule_enters_digests_only_when_paired_and_old_records_replay_with_the_papers():
    from snakecpg.learning.config.records import from_record, identity_dict
    from snakecpg.learning.config.validate import from_dict, to_dict

    paper = from_dict(RunConfig, {"learner": {"drive_rule": "paper"}})
    paired = from_dict(RunConfig, {"learner": {"drive_rule": "paired"}})
    assert not {"drive_rule", "drive_dither", "drive_rate"} & set(identity_dict(paper)["learner"])
    assert identity_dict(paired)["learner"]["drive_rule"] == "paired"
    old = to_dict(paper)
    for name in ("drive_rule", "drive_dither", "drive_block_s", "drive_settle_s", "drive_rate"):
        del old["learner"][name]  # a config.json written before the field
    assert from_record(old).learner.drive_rule == "paper"
    assert from_record(to_dict(paired)).learner.drive_rule == "paired"
    with pytest.raises(ConfigError, match="drive_rule"):
        from_dict(RunConfig, {"learner": {"drive_rule": "fast"}})


def _seed_result(seed: int, rewards: list[float]) -> dict:
    grid = [-0.1, 0.0, 0.1]
    return {
        "friction": 0.1,
        "seed": seed,
        "weights": [-0.0015, 0.001, 0.0],
        "w3_band": [-0.1, 0.1],
        "rows": [{"w3": w3, "mean_reward": r} for w3, r in zip(grid, rewards, strict=True)],
    }


def test_over_seeds_the_best_w3_has_an_interval_of_the_points_the_seeds_cannot_rank_below_it():
    """Three seeds: w3 = 0.1 is best in each; 0.0 trails it by a noisy margin (near best), -0.1 by a
    steady one (ranked below). The 95 % t-interval of a mean over 3 values is mean +- 4.303 s / sqrt 3."""
    results = [
        _seed_result(0, [0.0, 0.30, 0.31]),
        _seed_result(1, [0.02, 0.10, 0.30]),
        _seed_result(2, [0.01, 0.33, 0.32]),
    ]
    (summary,) = seed_summaries(results)
    assert summary["seeds"] == [0, 1, 2] and summary["best_w3"] == 0.1
    assert summary["near_best"] == [0.0, 0.1] and summary["best_w3_interval"] == [0.0, 0.1]
    top = summary["rows"][2]
    assert top["mean_reward"] == pytest.approx(0.31)
    half = 4.303 * np.std([0.31, 0.30, 0.32], ddof=1) / np.sqrt(3)
    assert top["interval"] == pytest.approx([0.31 - half, 0.31 + half])
    assert summary["spread"] == pytest.approx(0.31 - 0.01)
    assert t_interval([1.0]) == (1.0, 1.0)
    assert "best w3" in format_seed_summaries([summary])


def test_the_command_summarises_seeds(snakecpg):
    short = ["--points", "2", "--settle-s", "1", "--seconds", "2", "--jobs", "1", "--frictions", "1"]
    out = snakecpg("landscape", "--seeds", "2", "--seed", "4", *short, "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert [r["seed"] for r in doc["landscapes"]] == [4, 5]
    (summary,) = doc["summaries"]
    assert summary["seeds"] == [4, 5] and summary["best_w3"] in summary["near_best"]
    out = snakecpg("landscape", "--seeds", "0", *short)
    assert out.returncode == 2 and "--seeds" in out.stderr
