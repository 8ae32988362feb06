"""Experiments as commands: the paper reproduction over seeds and the robust-steering sweep.

Both run independent training runs in worker processes (``jobs``) and print tables. They take
minutes; the test suite checks the same behaviour on short runs.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from learning.config import ExperimentConfig, check_friction
from learning.experiment import run_experiment
from learning.pool import map_jobs

HEADING_TOLERANCE_DEG = 10.0
"""Success: mean |heading error| over the last 200 s at most this."""
MAX_ERROR_DEG = 30.0
"""Strict success also needs the largest |heading error| of the last 200 s at most this (no late loss
of the heading, no growing oscillation) and forward motion."""


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def rate_text(k: int, n: int) -> str:
    """``"11/12 (95% CI 0.65-0.99)"``."""
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} (95% CI {lo:.2f}-{hi:.2f})"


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
"""The 45 deg sweep's conditions. Any ``muF`` or ``switchFtoG`` names a condition too."""

_CONDITION_RE = re.compile(r"^mu([0-9.]+)$|^switch([0-9.]+)to([0-9.]+)$")


def parse_condition(name: str) -> SteeringCondition:
    """The condition ``name``: ``mu0.5`` (constant friction 0.5) or ``switch1.0to0.3``."""
    match = _CONDITION_RE.match(name)
    if match is None:
        raise ValueError(f"not a condition: {name!r} (write muF or switchFtoG, e.g. mu0.5, switch1.0to0.1)")
    try:
        if match.group(1) is not None:
            return SteeringCondition(name, check_friction(float(match.group(1))), None)
        return SteeringCondition(
            name, check_friction(float(match.group(2))), check_friction(float(match.group(3)))
        )
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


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


def steering_sweep(
    base: ExperimentConfig,
    conditions: list[str],
    seeds: list[int],
    offset_deg: float = 45.0,
    duration_s: float = 1000.0,
    switch_s: float = 500.0,
    jobs: int = 2,
    runs_dir: str | None = None,
    offsets_deg: list[float] | None = None,
) -> list[dict[str, Any]]:
    """Run every (condition, seed, offset) combination; return one result dict per run. The offsets
    are ``offsets_deg`` (signed), or +-``offset_deg`` (both sides)."""
    offsets = offsets_deg if offsets_deg is not None else [offset_deg, -offset_deg]
    tasks = []
    for name in conditions:
        cond = parse_condition(name)
        for seed in seeds:
            for offset in offsets:
                cfg = steering_config(base, cond, seed, offset, duration_s, switch_s)
                tags = {
                    "condition": name,
                    "seed": seed,
                    "offset_deg": offset,
                    "side": 1 if offset >= 0 else -1,
                }
                tasks.append((cfg, runs_dir, tags))
    results = map_jobs(_run_one, tasks, jobs)
    for r in results:
        last = r["summary"]["phases"][-1]
        err = last["heading_error_deg_last200"]
        worst = last.get("max_heading_error_deg_last200")
        speed = last["forward_speed_mps_last200"]
        r["heading_error_deg_last200"] = err
        r["max_heading_error_deg_last200"] = worst
        r["forward_speed_mps_last200"] = speed
        r["final_weights"] = last["final_weights"]
        r["success"] = err is not None and err <= HEADING_TOLERANCE_DEG
        r["strict_success"] = bool(
            r["success"] and worst is not None and worst <= MAX_ERROR_DEG and speed is not None and speed > 0
        )
    return results


def format_steering(results: list[dict[str, Any]], offset_deg: float) -> str:
    """Success table of :func:`steering_sweep`, with 95 % Wilson intervals per condition."""
    lines = [
        "Robust steering: start off the target by the offset (or, for a switch, re-targeted by it at the "
        "switch);",
        f"success = mean |heading error| over the last 200 s <= {HEADING_TOLERANCE_DEG:g} deg; strict also "
        f"max <= {MAX_ERROR_DEG:g} deg and forward speed > 0",
        "",
        f"{'condition':<16}{'seed':>5}{'offset':>7}{'err last200':>12}{'max':>7}{'speed':>8}"
        f"{'w1':>10}{'w2':>10}{'w3':>10}  ok  strict",
    ]
    by_cond: dict[str, list[tuple[bool, bool]]] = {}
    for r in results:
        w = r["final_weights"]
        err = r["heading_error_deg_last200"]
        worst = r.get("max_heading_error_deg_last200")
        offset = r.get("offset_deg", r["side"] * offset_deg)
        lines.append(
            f"{r['condition']:<16}{r['seed']:>5}{offset:>+7g}"
            f"{err if err is not None else math.nan:>12.1f}{worst if worst is not None else math.nan:>7.1f}"
            f"{r['forward_speed_mps_last200'] or 0.0:>8.3f}"
            f"{w[0]:>10.4f}{w[1]:>10.4f}{w[2]:>10.4f}  {'yes' if r['success'] else 'NO ':<4}"
            f"{'yes' if r.get('strict_success') else 'NO'}"
        )
        by_cond.setdefault(r["condition"], []).append((r["success"], bool(r.get("strict_success"))))
    lines.append("")
    total = [0, 0, 0]
    for name, oks in by_cond.items():
        k = sum(a for a, _ in oks)
        k_strict = sum(b for _, b in oks)
        total = [total[0] + k, total[1] + k_strict, total[2] + len(oks)]
        lines.append(f"{name:<16} success {rate_text(k, len(oks))}   strict {rate_text(k_strict, len(oks))}")
    lines.append(
        f"{'all':<16} success {rate_text(total[0], total[2])}   strict {rate_text(total[1], total[2])}"
    )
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
    return map_jobs(_run_one, tasks, jobs)


def evaluate_policy(
    base: ExperimentConfig,
    weights: list[float],
    friction: float,
    seed: int,
    settle_s: float = 50.0,
    seconds: float = 300.0,
) -> dict[str, float]:
    """Run the actor ``weights`` frozen (learning off, exploration noise on) at ``friction`` from an
    aligned start; mean reward eq. (9) and mean |heading error| after ``settle_s``, over ``seconds``."""
    from learning.experiment import Trainer

    trainer = Trainer(
        base.frozen_policy(weights, friction, seed, settle_s + seconds), runs_dir=None, plots=False
    )
    rewards, errors = [], []
    while not trainer.finished:
        rec = trainer.step()
        if rec.t_s > settle_s:
            rewards.append(rec.reward)
            errors.append(abs(rec.features[0]))
    return {
        "mean_reward": float(sum(rewards) / len(rewards)),
        "heading_error_deg": math.degrees(sum(errors) / len(errors)),
    }


def _evaluate_one(args: tuple) -> dict[str, float]:
    return evaluate_policy(*args)


def adaptation(
    base: ExperimentConfig,
    results: list[dict[str, Any]],
    friction: float | None = None,
    jobs: int = 2,
    settle_s: float = 50.0,
    seconds: float = 300.0,
) -> list[dict[str, Any]]:
    """For every learning run of :func:`reproduction`: the policy at the end of its first phase
    (before the friction change) and the final one, each evaluated frozen at the last phase's friction
    (:func:`evaluate_policy`, same seed). Whether adapting paid shows as a higher mean reward."""
    runs = [r for r in results if r["learning"] and len(r["summary"]["phases"]) >= 2]
    tasks = []
    for r in runs:
        phases = r["summary"]["phases"]
        mu = friction if friction is not None else phases[-1]["friction"]
        for which in (phases[0], phases[-1]):
            tasks.append((base, which["final_weights"], mu, r["seed"], settle_s, seconds))
    evaluated = map_jobs(_evaluate_one, tasks, jobs)
    out = []
    for i, r in enumerate(runs):
        phases = r["summary"]["phases"]
        before, after = evaluated[2 * i], evaluated[2 * i + 1]
        out.append(
            {
                "seed": r["seed"],
                "friction": tasks[2 * i][2],
                "weights_before": phases[0]["final_weights"],
                "weights_after": phases[-1]["final_weights"],
                "before": before,
                "after": after,
                "adapted_earns_more": after["mean_reward"] > before["mean_reward"],
            }
        )
    return out


def format_adaptation(rows: list[dict[str, Any]]) -> str:
    """Paired table of :func:`adaptation`."""
    lines = [
        "Adaptation: the policy before the friction change and the final one, each frozen (learning off)",
        "for 300 s at the final friction after 50 s to settle, aligned start, same seed",
        f"{'seed':>4} {'mu':>5} {'reward before':>14} {'after':>8} {'err before':>11} {'after':>7}"
        f"  {'w before':>28}  {'w after':>28}  pays",
    ]
    for r in rows:
        wb = " ".join(f"{w:+.4f}" for w in r["weights_before"])
        wa = " ".join(f"{w:+.4f}" for w in r["weights_after"])
        before, after = r["before"], r["after"]
        lines.append(
            f"{r['seed']:>4} {r['friction']:>5g} {before['mean_reward']:>+14.3f}"
            f" {after['mean_reward']:>+8.3f}"
            f" {before['heading_error_deg']:>11.1f} {after['heading_error_deg']:>7.1f}  {wb:>28}  {wa:>28}"
            f"  {'yes' if r['adapted_earns_more'] else 'NO'}"
        )
    k = sum(r["adapted_earns_more"] for r in rows)
    lines.append(f"adapted policy earns more: {rate_text(k, len(rows))}")
    return "\n".join(lines)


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
    lines.append(f"learning runs meeting the criterion in every phase: {rate_text(ok_runs, n_learning)}")
    return "\n".join(lines)


def save_results(results: list[dict[str, Any]], path: str | Path) -> None:
    """Write the raw results (with each run's summary) as JSON."""
    Path(path).write_text(json.dumps(results, indent=2) + "\n")
