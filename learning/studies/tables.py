"""The shipped tables of the best common drive w3 across frictions, one per plant: the page's display
aid (the learner never reads them), drawn beside a run's w3 at the friction it is on.

Each table is :func:`snakecpg.learning.studies.landscape_seeds.seed_summaries`' best w3 of the mean
landscape over :data:`TABLE_SEEDS` at :data:`TABLE_FRICTIONS`, steering :data:`TABLE_STEERING`
(``snakecpg landscape --write-table --config configs/<plant>-plant.toml`` remakes a plant's table; the
numbers: docs/results.md#two-plants-the-landscape-of-the-common-drive).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

import numpy as np

from snakecpg.learning.config.presets import with_plant
from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.studies.landscape import Policy, landscapes
from snakecpg.learning.studies.landscape_seeds import seed_summaries

TABLE_FILES = {
    "ideal": Path(__file__).with_name("landscape_table_ideal.json"),
    "faithful": Path(__file__).with_name("landscape_table_faithful.json"),
}
"""Each plant's shipped table (:mod:`snakecpg.learning.config.presets`)."""
TABLE_FRICTIONS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
"""The frictions of the tables (the best w3 is held at the ends, interpolated in log friction
between)."""
TABLE_STEERING = (-0.0015, 0.001)
"""The steering gains (w1, w2) the tables are measured with: a typical learned pair."""
TABLE_SEEDS = (0, 1, 2)
"""The seeds whose mean landscape gives the best w3."""
TABLE_POINTS, TABLE_SETTLE_S, TABLE_SECONDS = 13, 30.0, 150.0
"""Points across the band, the settling time left out and the time averaged per frozen run (sim s)."""


def table_plant(cfg: RunConfig) -> str:
    """Which shipped table belongs to a run of ``cfg``: "faithful" for limited motors, else "ideal"."""
    return "faithful" if cfg.system.motor.limited else "ideal"


@functools.cache
def shipped_table(plant: str) -> dict[str, Any]:
    """The shipped table of ``plant`` ("ideal" or "faithful"): ``frictions``, ``best_w3`` with its
    ``best_w3_interval`` (the w3 values the seeds cannot rank below the best), ``best_in_band`` (its
    mean reward per control step), per friction the landscape itself (``w3``, the grid across the
    band, and ``mean_reward``, the mean over the seeds at each), ``command`` and what it was
    measured with."""
    return json.loads(TABLE_FILES[plant].read_text())


def best_w3_at(frictions: Any, plant: str, table: dict[str, Any] | None = None) -> np.ndarray:
    """The best w3 of ``plant``'s shipped table (or of ``table``, if given) at each friction of
    ``frictions``, interpolated linearly in log(friction) between its frictions and held at its ends."""
    table = table or shipped_table(plant)
    mu = np.log(np.clip(np.asarray(frictions, dtype=float), 1e-9, None))
    return np.interp(mu, np.log(table["frictions"]), table["best_w3"])


def table_of(summaries: list[dict[str, Any]], plant: str, command: str) -> dict[str, Any]:
    """The table of ``plant`` from ``seed_summaries`` at the table's frictions (in their order)."""
    return {
        "command": command,
        "plant": plant,
        "steering": list(summaries[0]["steering"]),
        "seeds": list(summaries[0]["seeds"]),
        "settle_s": TABLE_SETTLE_S,
        "seconds": TABLE_SECONDS,
        "frictions": [s["friction"] for s in summaries],
        "best_w3": [round(s["best_w3"], 6) for s in summaries],
        "best_w3_interval": [[round(v, 6) for v in s["best_w3_interval"]] for s in summaries],
        "best_in_band": [round(s["best_reward"], 6) for s in summaries],
        "w3": [[round(row["w3"], 6) for row in s["rows"]] for s in summaries],
        "mean_reward": [[round(row["mean_reward"], 6) for row in s["rows"]] for s in summaries],
    }


def write_table(plant: str, jobs: int = 2, path: Path | None = None) -> dict[str, Any]:
    """Measure the table of ``plant`` (the default config with that plant's fields,
    :func:`snakecpg.learning.config.presets.with_plant`) and write it to ``path`` (default: the
    plant's shipped file). About 49,000 simulated s."""
    cfg = with_plant(RunConfig(), plant)
    items = [
        (cfg, Policy((*TABLE_STEERING, 0.0), seed), mu) for seed in TABLE_SEEDS for mu in TABLE_FRICTIONS
    ]
    results = landscapes(items, TABLE_POINTS, TABLE_SETTLE_S, TABLE_SECONDS, jobs=jobs)
    table = table_of(
        seed_summaries(results),
        plant,
        f"snakecpg landscape --write-table --config configs/{plant}-plant.toml",
    )
    (path or TABLE_FILES[plant]).write_text(json.dumps(table, indent=1) + "\n")
    return table


def table_normalised_regret(
    w3: float, friction: float, plant: str, table: dict[str, Any] | None = None
) -> float:
    """The normalised regret of a common drive ``w3`` on ``plant``'s shipped landscape at ``friction``
    (one of the table's frictions): (best - R(w3)) / (best - worst), R the mean reward interpolated
    linearly between the grid's points and held at the band's ends; 0 at the best, 1 at the worst.
    The landscape is the table's (its typical steering, frozen), not the policy's own."""
    table = table or shipped_table(plant)
    if friction not in table["frictions"]:
        raise ValueError(f"friction: the table has {table['frictions']}, got {friction!r}")
    k = table["frictions"].index(friction)
    rewards = np.asarray(table["mean_reward"][k])
    own = float(np.interp(w3, table["w3"][k], rewards))
    best, worst = float(rewards.max()), float(rewards.min())
    return (best - own) / (best - worst) if best > worst else 0.0
