"""``snakecpg ablation``: an ablation experiment's table from its run folders, and the normalised
regret on a plant's shipped landscape."""

import json

import numpy as np
import pytest

from snakecpg.learning.experiments.running import run_experiment
from snakecpg.learning.experiments.spec import load_experiment
from snakecpg.learning.studies.ablation import ablation_rows, format_ablation
from snakecpg.learning.studies.tables import shipped_table, table_normalised_regret


@pytest.mark.parametrize("plant", ["ideal", "faithful"])
def test_the_normalised_regret_is_0_at_the_landscapes_best_and_1_at_its_worst(plant):
    table = shipped_table(plant)
    for k, mu in enumerate(table["frictions"]):
        rewards = np.asarray(table["mean_reward"][k])
        grid = table["w3"][k]
        assert table_normalised_regret(grid[int(rewards.argmax())], mu, plant) == 0.0
        assert table_normalised_regret(grid[int(rewards.argmin())], mu, plant) == pytest.approx(1.0)
        # halfway between two grid points: the reward halfway between theirs
        mid = 0.5 * (grid[0] + grid[1])
        half = 0.5 * (rewards[0] + rewards[1])
        assert table_normalised_regret(mid, mu, plant) == pytest.approx(
            (rewards.max() - half) / (rewards.max() - rewards.min())
        )
    with pytest.raises(ValueError, match="friction"):
        table_normalised_regret(0.0, 0.3, plant)


@pytest.mark.slow  # 4 runs of 3 s and the command twice: about 9 s
def test_an_ablation_table_has_a_row_per_case_in_order_and_names_what_differs(tmp_path, snakecpg):
    """Two cases (learning on and off) of 3 s each, friction 1 then 0.1 at 1.5 s, two seeds: a row per
    case in the file's order, per phase the seeds that hold, w3, the error and the normalised regret
    with intervals that hold their means; the text table and the JSON come from the command."""
    path = tmp_path / "tiny.toml"
    path.write_text(
        'name = "tiny-ablation"\n[base]\nduration_s = 3.0\nfriction_schedule = [[0, 1.0], [1.5, 0.1]]\n'
        "[cases.learning]\n[cases.frozen.learner]\nlearning = false\ninitial_weights = [0.0, 0.0, 0.15]\n"
        "[grid]\nseed = [0, 1]\n"
    )
    folder = tmp_path / "tiny"
    run_experiment(load_experiment(path), folder, jobs=1)
    rows = ablation_rows(folder)
    assert [row["case"] for row in rows] == ["case=learning", "case=frozen"]
    for row in rows:
        assert row["seeds"] == [0, 1] and [p["end_s"] for p in row["phases"]] == [1.5, 3.0]
        for p in row["phases"]:
            assert 0 <= p["held"] <= p["n"] == 2
            for name in ("w3", "error_deg", "normalised_regret"):
                lo, hi = p[name]["interval"]
                assert lo <= p[name]["mean"] <= hi
    frozen = rows[1]["phases"]
    assert [p["w3"]["mean"] for p in frozen] == pytest.approx([0.15, 0.15])  # held: no learning
    assert [p["normalised_regret"]["mean"] for p in frozen] == pytest.approx([0.0, 0.0])  # the top
    assert rows[0]["phases"][0]["w3"]["mean"] == pytest.approx(0.0, abs=1e-9)  # warm-up: w3 not moved
    # w3's intervals (0 against 0.15, both of zero width) do not overlap: a measured difference
    assert "w3@1.5" in rows[1]["differs_from_previous"]
    out = snakecpg("ablation", str(folder))
    assert out.returncode == 0 and "| case=frozen | 2 |" in out.stdout and "w3@1.5" in out.stdout
    assert format_ablation(rows) == out.stdout.rstrip("\n")
    out = snakecpg("ablation", str(folder), "--json")
    assert json.loads(out.stdout)["rows"][1]["case"] == "case=frozen"
    # A case whose runs have not finished (an experiment under way) is a row that says so.
    for summary in folder.glob("runs/*frozen*/summary.json"):
        summary.unlink()
    rows = ablation_rows(folder)
    assert rows[1]["phases"] == [] and rows[1]["differs_from_previous"] is None
    assert format_ablation(rows).splitlines()[-1].endswith("| not run |")
