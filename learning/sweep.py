"""Experiments as commands: the paper reproduction over seeds and the robust-steering sweep.

Both run independent training runs in worker processes (``jobs``) and print tables. They take
minutes; the test suite checks the same behaviour on short runs.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from learning.config import ExperimentConfig
from learning.experiment import run_experiment

HEADING_TOLERANCE_DEG = 10.0
"""Success: mean |heading error| over the last 200 s at most this."""


@dataclass(frozen=True)
class SteeringCondition:
    """One condition of the robust-steering sweep."""

    name: str
    first_friction: float
    second_friction: float | None
    """None: no switch. Otherwise the friction after ``switch_s``, together with a re-target."""


STEERING_CONDITIONS = {
    "mu1.0": SteeringCondition("mu1.0", 1.0, None),
    "mu0.1": SteeringCondition("mu0.1", 0.1, None),
    "switch1.0to0.1": SteeringCondition("switch1.0to0.1", 1.0, 0.1),
    "switch0.1to1.0": SteeringCondition("switch0.1to1.0", 0.1, 1.0),
}


def steering_config(
    base: ExperimentConfig,
    condition: SteeringCondition,
    seed: int,
    offset_deg: float,
    duration_s: float,
    switch_s: float,
) -> ExperimentConfig:
    """Config of one steering run.

    Without a switch: start ``offset_deg`` off the target and run ``duration_s``. With a switch: start
    aligned at the first friction, learn for ``switch_s``, then change the friction and turn the
    target by ``offset_deg`` at once, and run ``duration_s`` more; success is judged on the last
    200 s.
    """
    if condition.second_friction is None:
        return replace(
            base,
            seed=seed,
            duration_s=duration_s,
            friction_schedule=((0.0, condition.first_friction),),
            target_heading_deg=0.0,
            initial_heading_deg=offset_deg,
            target_schedule=(),
        )
    return replace(
        base,
        seed=seed,
        duration_s=switch_s + duration_s,
        friction_schedule=((0.0, condition.first_friction), (switch_s, condition.second_friction)),
        target_heading_deg=0.0,
        initial_heading_deg=0.0,
        target_schedule=((switch_s, -offset_deg),),
    )


def _run_one(args: tuple[ExperimentConfig, str | None, dict[str, Any]]) -> dict[str, Any]:
    cfg, runs_dir, tags = args
    _, summary = run_experiment(cfg, runs_dir=runs_dir, plots=runs_dir is not None)
    return {**tags, "summary": summary}


def _map(jobs: int, tasks: list) -> list[dict[str, Any]]:
    if jobs <= 1:
        return [_run_one(t) for t in tasks]
    ctx = mp.get_context("spawn")
    with ctx.Pool(jobs) as pool:
        return list(pool.imap(_run_one, tasks))


def steering_sweep(
    base: ExperimentConfig,
    conditions: list[str],
    seeds: list[int],
    offset_deg: float = 45.0,
    duration_s: float = 1000.0,
    switch_s: float = 500.0,
    jobs: int = 2,
    runs_dir: str | None = None,
) -> list[dict[str, Any]]:
    """Run every (condition, seed, side) combination; return one result dict per run."""
    tasks = []
    for name in conditions:
        cond = STEERING_CONDITIONS[name]
        for seed in seeds:
            for side in (+1, -1):
                cfg = steering_config(base, cond, seed, side * offset_deg, duration_s, switch_s)
                tasks.append((cfg, runs_dir, {"condition": name, "seed": seed, "side": side}))
    results = _map(jobs, tasks)
    for r in results:
        last = r["summary"]["phases"][-1]
        err = last["heading_error_deg_last200"]
        r["heading_error_deg_last200"] = err
        r["forward_speed_mps_last200"] = last["forward_speed_mps_last200"]
        r["final_weights"] = last["final_weights"]
        r["success"] = err is not None and err <= HEADING_TOLERANCE_DEG
    return results


def format_steering(results: list[dict[str, Any]], offset_deg: float) -> str:
    """Success table of :func:`steering_sweep`."""
    lines = [
        f"Robust steering: start {offset_deg:g} deg off (or re-targeted by {offset_deg:g} deg at the "
        "switch);",
        f"success = mean |heading error| over the last 200 s <= {HEADING_TOLERANCE_DEG:g} deg",
        "",
        f"{'condition':<16}{'seed':>5}{'side':>6}{'err last200 (deg)':>19}{'speed (m/s)':>13}"
        f"{'w1':>10}{'w2':>10}{'w3':>10}  ok",
    ]
    by_cond: dict[str, list[bool]] = {}
    for r in results:
        w = r["final_weights"]
        err = r["heading_error_deg_last200"]
        lines.append(
            f"{r['condition']:<16}{r['seed']:>5}{'+' if r['side'] > 0 else '-':>6}"
            f"{err if err is not None else float('nan'):>19.1f}"
            f"{r['forward_speed_mps_last200'] or 0.0:>13.3f}"
            f"{w[0]:>10.4f}{w[1]:>10.4f}{w[2]:>10.4f}  {'yes' if r['success'] else 'NO'}"
        )
        by_cond.setdefault(r["condition"], []).append(r["success"])
    lines.append("")
    for name, oks in by_cond.items():
        lines.append(f"{name:<16} {sum(oks)}/{len(oks)} succeeded")
    return "\n".join(lines)


def reproduction(
    base: ExperimentConfig,
    seeds: list[int],
    jobs: int = 2,
    runs_dir: str | None = None,
    include_no_learning: bool = True,
) -> list[dict[str, Any]]:
    """The paper's experiment (``base``, default 3000 s, friction 1.0 then 0.1) for every seed, plus
    one run with learning disabled (seed of the first)."""
    tasks = [(replace(base, seed=s), runs_dir, {"seed": s, "learning": True}) for s in seeds]
    if include_no_learning:
        frozen = replace(base, seed=seeds[0], learner=replace(base.learner, learning=False))
        tasks.append((frozen, runs_dir, {"seed": seeds[0], "learning": False}))
    return _map(jobs, tasks)


def format_reproduction(results: list[dict[str, Any]]) -> str:
    """Per-phase table of :func:`reproduction`; success per the issue's criterion."""
    lines = [
        "Paper reproduction: per friction phase, last 200 s",
        f"{'seed':>4} {'learn':>5} {'phase':>12} {'mu':>5} {'err (deg)':>10} {'speed (m/s)':>12} "
        f"{'reward':>8} {'w1':>9} {'w2':>9} {'w3':>9}  ok",
    ]
    ok_runs = 0
    n_learning = 0
    for r in results:
        phases = r["summary"]["phases"]
        run_ok = True
        for p in phases:
            err = p["heading_error_deg_last200"]
            speed = p["forward_speed_mps_last200"]
            ok = err is not None and err <= HEADING_TOLERANCE_DEG and speed is not None and speed > 0
            run_ok &= ok
            w = p["final_weights"]
            lines.append(
                f"{r['seed']:>4} {'yes' if r['learning'] else 'no':>5} "
                f"{p['start_s']:>5.0f}-{p['end_s']:<6.0f} {p['friction']:>5g} "
                f"{err if err is not None else math.nan:>10.1f} {speed or 0.0:>12.3f} "
                f"{p['mean_reward_last200'] or 0.0:>8.3f} {w[0]:>9.4f} {w[1]:>9.4f} {w[2]:>9.4f}"
                f"  {'yes' if ok else 'NO'}"
            )
        if r["learning"]:
            n_learning += 1
            ok_runs += run_ok
    lines.append("")
    lines.append(f"learning runs meeting the criterion in every phase: {ok_runs}/{n_learning}")
    return "\n".join(lines)


def save_results(results: list[dict[str, Any]], path: str | Path) -> None:
    """Write the raw results (with each run's summary) as JSON."""
    Path(path).write_text(json.dumps(results, indent=2) + "\n")
