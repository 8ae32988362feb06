"""``snakecpg landscape``: the reward landscape over the common drive w3, and a policy's regret.

For a policy (w1, w2, w3) at friction mu:

* **the landscape** is the frozen mean reward eq. (9) at each w3 of a grid over the whole drive band
  (``learner.drive_min - drive_offset`` to ``drive_max - drive_offset``, both ends included), the policy's
  steering gains w1, w2 kept. *Frozen* is :func:`snakecpg.learning.experiments.reproduction.evaluate_policy`:
  learning off, the exploration noise on, an aligned start, ``settle_s + seconds`` simulated s, the mean over
  t > ``settle_s``, the policy's seed;
* **best in band** is the landscape's largest mean reward, and the w3 that earned it;
* **regret** is best in band minus the policy's own frozen mean reward (its own w3), per control
  step. It can be slightly negative where the policy's w3 lies between grid points and earns more
  than either;
* **normalised regret** is the regret over the landscape's range, (best - own) / (best - worst in
  band): 0 at the best, 1 at the worst, whatever the reward's scale at that friction, so a policy
  that sits at the band's top where the top is not best cannot hide behind a flat landscape (0 where
  the landscape is flat to the last digit).

The policy can be given by its weights or taken from a run folder at a time (its metrics.csv
weights then, its config and seed; the friction it ran at then unless one is given).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snakecpg.learning.config.records import from_record
from snakecpg.learning.config.run import ConfigError, RunConfig, check_friction
from snakecpg.learning.experiments.pool import map_jobs
from snakecpg.learning.record.files import read_config, read_metrics

DEFAULT_POINTS = 7
"""w3 values in the grid by default (the band's ends included)."""
DEFAULT_SETTLE_S = 50.0
"""Simulated seconds left out at the start of each frozen run by default."""
REGRET_SMALL = 0.05
"""A regret at most this (reward per control step) counts as small (docs/results.md#the-drives-regret)."""
DEFAULT_SECONDS = 300.0
"""Simulated seconds averaged in each frozen run by default (so each lasts 350 s)."""


@dataclass(frozen=True)
class Policy:
    """An actor to evaluate: its weights (w1, w2, w3), the seed of its noise, where it came from."""

    weights: tuple[float, float, float]
    """Actor weights (w1, w2, w3) of eqs. (11)-(12)."""
    seed: int
    """Seed of the frozen runs (the run's seed, for a policy taken from a run)."""
    friction: float | None = None
    """The friction its run had at ``t_s`` (None for a policy given by its weights)."""
    t_s: float | None = None
    """The sim time (s) of the metrics row it was read from (None for one given by its weights)."""
    run_dir: str | None = None
    """The run folder it was read from, if any."""


def w3_band(cfg: RunConfig) -> tuple[float, float]:
    """The band of w3 of ``cfg``'s learner
    (:attr:`snakecpg.learning.learner.actor_critic.LearnerConfig.w3_band`)."""
    return cfg.learner.w3_band


def w3_grid(cfg: RunConfig, points: int = DEFAULT_POINTS) -> list[float]:
    """``points`` evenly spaced w3 values over :func:`w3_band`, both ends included."""
    if points < 2:
        raise ConfigError(f"points: must be >= 2 (the band's two ends), got {points}")
    lo, hi = w3_band(cfg)
    return [float(w) for w in np.linspace(lo, hi, points)]


def policy_from_run(run_dir: str | Path, at_s: float | None = None) -> tuple[RunConfig, Policy]:
    """The config of the run in ``run_dir`` and its policy at sim time ``at_s`` (the last metrics row
    at or before it; the last row of all when None). ConfigError if the folder has no such row."""
    run_dir = Path(run_dir)
    try:
        doc = read_config(run_dir)
        metrics = read_metrics(run_dir)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{run_dir}: not a readable run folder ({exc})") from None
    t = metrics["t_s"]
    if len(t) == 0:
        raise ConfigError(f"{run_dir}: metrics.csv has no rows yet")
    if at_s is None:
        i = len(t) - 1
    else:
        if not math.isfinite(at_s):
            raise ConfigError(f"--at: must be finite, got {at_s}")
        i = bisect.bisect_right(t.tolist(), at_s + 1e-9) - 1
        if i < 0:
            raise ConfigError(f"--at {at_s:g}: the run's first row is at {t[0]:g} s")
    cfg = from_record(doc["config"])
    weights = (float(metrics["w1"][i]), float(metrics["w2"][i]), float(metrics["w3"][i]))
    policy = Policy(weights, cfg.seed, float(metrics["friction"][i]), float(t[i]), str(run_dir))
    return cfg, policy


def _evaluate(task: tuple) -> dict[str, float]:
    from snakecpg.learning.experiments.reproduction import evaluate_policy

    return evaluate_policy(*task)


def landscape(
    base: RunConfig,
    policy: Policy,
    friction: float,
    points: int = DEFAULT_POINTS,
    settle_s: float = DEFAULT_SETTLE_S,
    seconds: float = DEFAULT_SECONDS,
    jobs: int = 2,
) -> dict[str, Any]:
    """The landscape over w3 for ``policy``'s steering gains at ``friction``, its best in band, the
    policy's own frozen reward and its regret (the module's docstring defines each)."""
    return landscapes([(base, policy, friction)], points, settle_s, seconds, jobs)[0]


def landscapes(
    items: list[tuple[RunConfig, Policy, float]],
    points: int = DEFAULT_POINTS,
    settle_s: float = DEFAULT_SETTLE_S,
    seconds: float = DEFAULT_SECONDS,
    jobs: int = 2,
) -> list[dict[str, Any]]:
    """:func:`landscape` for each (config, policy, friction) of ``items``, their frozen runs all in
    one pool of ``jobs`` processes."""
    if not (settle_s >= 0 and seconds > 0 and math.isfinite(settle_s + seconds)):
        raise ConfigError(f"settle_s >= 0 and seconds > 0 must be finite, got {settle_s}, {seconds}")
    tasks, grids = [], []
    for base, policy, friction in items:
        check_friction(friction)
        w1, w2, own_w3 = policy.weights
        grid = w3_grid(base, points)
        grids.append(grid)
        tasks += [(base, [w1, w2, w3], friction, policy.seed, settle_s, seconds) for w3 in grid]
        tasks.append((base, [w1, w2, own_w3], friction, policy.seed, settle_s, seconds))
    results = map_jobs(_evaluate, tasks, jobs)
    out = []
    for k, ((_, policy, friction), grid) in enumerate(zip(items, grids, strict=True)):
        mine = results[k * (points + 1) : (k + 1) * (points + 1)]
        out.append(_landscape_result(policy, friction, grid, mine, settle_s, seconds, items[k][0]))
    return out


def _landscape_result(
    policy: Policy,
    friction: float,
    grid: list[float],
    results: list[dict[str, float]],
    settle_s: float,
    seconds: float,
    base: RunConfig,
) -> dict[str, Any]:
    rows = [
        {"w3": w3, "mean_reward": r["mean_reward"], "heading_error_deg": r["heading_error_deg"]}
        for w3, r in zip(grid, results[:-1], strict=True)
    ]
    best = max(rows, key=lambda row: row["mean_reward"])
    worst = min(rows, key=lambda row: row["mean_reward"])
    own = results[-1]
    regret = best["mean_reward"] - own["mean_reward"]
    span = best["mean_reward"] - worst["mean_reward"]
    return {
        "friction": friction,
        "seed": policy.seed,
        "weights": list(policy.weights),
        "from_run": policy.run_dir,
        "at_s": policy.t_s,
        "run_friction": policy.friction,
        "settle_s": settle_s,
        "seconds": seconds,
        "w3_band": list(w3_band(base)),
        "rows": rows,
        "best_w3": best["w3"],
        "best_in_band": best["mean_reward"],
        "own_reward": own["mean_reward"],
        "own_heading_error_deg": own["heading_error_deg"],
        "regret": regret,
        "worst_w3": worst["w3"],
        "worst_in_band": worst["mean_reward"],
        "normalised_regret": regret / span if span > 0 else 0.0,
    }


def format_landscape(result: dict[str, Any]) -> str:
    """A table of :func:`landscape`'s result."""
    w = result["weights"]
    source = (
        f"run {result['from_run']} at {result['at_s']:g} s (friction {result['run_friction']:g} then)"
        if result["from_run"]
        else "weights given"
    )
    lines = [
        f"Landscape over w3 at friction {result['friction']:g}, seed {result['seed']}: frozen runs "
        f"(learning off, noise on, aligned start), mean reward over {result['seconds']:g} s after "
        f"{result['settle_s']:g} s",
        f"policy w = ({w[0]:+.4f}, {w[1]:+.4f}, {w[2]:+.4f}), {source}",
        f"{'w3':>8} {'mean reward':>12} {'|err| deg':>10}",
    ]
    for row in result["rows"]:
        mark = "  <- best in band" if row["w3"] == result["best_w3"] else ""
        lines.append(
            f"{row['w3']:>+8.4f} {row['mean_reward']:>+12.4f} {row['heading_error_deg']:>10.1f}{mark}"
        )
    lines += [
        f"{'own':>8} {result['own_reward']:>+12.4f} {result['own_heading_error_deg']:>10.1f}"
        f"  (w3 = {w[2]:+.4f})",
        f"best in band {result['best_in_band']:+.4f} at w3 = {result['best_w3']:+.4f}; "
        f"regret {result['regret']:+.4f} per control step; worst in band {result['worst_in_band']:+.4f} "
        f"at w3 = {result['worst_w3']:+.4f}; normalised regret {result['normalised_regret']:+.3f}",
    ]
    return "\n".join(lines)


def format_regrets(results: list[dict[str, Any]]) -> str:
    """One line per landscape of ``results``: the policy, its best in band and its regret, then how
    many regrets are at most 0.05 per control step."""
    lines = [
        f"{'run':<28} {'t s':>6} {'mu':>5} {'w3':>8} {'best w3':>8} {'best':>8} {'own':>8} {'regret':>8}"
    ]
    for r in results:
        name = Path(r["from_run"]).name if r["from_run"] else "weights given"
        at = f"{r['at_s']:.0f}" if r["at_s"] is not None else "-"
        lines.append(
            f"{name:<28} {at:>6} {r['friction']:>5g} {r['weights'][2]:>+8.4f} {r['best_w3']:>+8.4f} "
            f"{r['best_in_band']:>+8.4f} {r['own_reward']:>+8.4f} {r['regret']:>+8.4f}"
        )
    small = sum(1 for r in results if r["regret"] <= REGRET_SMALL)
    lines.append(f"regret <= {REGRET_SMALL:g}: {small} of {len(results)}")
    return "\n".join(lines)
