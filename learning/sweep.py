"""The experiment commands ``snakecpg reproduce`` and ``snakecpg sweep``: thin aliases of experiment
files (:mod:`learning.study`).

Each builds the experiment its flags describe (:func:`steering_study`, :func:`reproduction_study`),
runs it with :func:`run_alias` (:func:`learning.study.run_study`: local pool or Ray, resumable, into
an experiment folder) and prints its own table from the runs' summaries. With the default flags the
experiment is a shipped file's exactly (``sweep --seeds 5`` is ``sweep-45``, ``sweep --frictions
0.05,0.2,0.5,1.0,2.0 --offsets 45,-45,90,-90 --seeds 3`` is ``steering-grid``, ``reproduce --seeds 10
--no-frozen-run`` is ``paper-10-seeds``), so it shares that file's name and folder. They take minutes;
the test suite checks the same behaviour on short runs.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from learning.config import ConfigError, ExperimentConfig, check_friction, merge
from learning.pool import map_jobs
from learning.study import (
    Study,
    parse_study,
    rate_text,
    read_summary,
    run_study,
    shipped_twin,
    to_toml,
    wilson_interval,
)

__all__ = ["rate_text", "wilson_interval"]  # here since the first version; learning.study has them

HEADING_TOLERANCE_DEG = 10.0
"""Success: mean |heading error| over the last 200 s at most this."""
MAX_ERROR_DEG = 30.0
"""Strict success also needs the largest |heading error| of the last 200 s at most this (no late loss
of the heading, no growing oscillation) and forward motion."""

Tags = dict[str, dict[str, Any]]
"""Per run id: what the command's table shows of the run (condition, seed, offset; or seed, learning)."""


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


def _named(doc: dict[str, Any], stem: str) -> Study:
    """The study of ``doc``: a shipped experiment if one runs exactly these runs, else ``doc`` named
    ``<stem>-<digest>`` (different flags, different folders)."""
    study = parse_study(doc)
    twin = shipped_twin(study)
    if twin is not None:
        return twin
    named = {**doc, "name": f"{stem}-{study.digest()[:8]}"}
    return parse_study(named, to_toml(named))


def _unique(values: list[Any], what: str) -> None:
    seen = [v for i, v in enumerate(values) if v in values[:i]]
    if seen:
        raise ConfigError(f"{what}: {seen[0]} given twice")


def steering_study(
    base: dict[str, Any],
    conditions: list[str],
    seeds: list[int],
    offset_deg: float = 45.0,
    duration_s: float = 1000.0,
    switch_s: float = 500.0,
    offsets_deg: list[float] | None = None,
) -> tuple[Study, Tags]:
    """The experiment of ``snakecpg sweep``: every (condition, seed, offset) run of
    :func:`steering_config` on top of the config overrides ``base``; the offsets are ``offsets_deg``
    (signed), or +-``offset_deg`` (both sides). Constant frictions only: a grid of friction, offset
    and seed (as ``steering-grid``); with a switch: one case per (condition, offset), seeds as the grid
    (as ``sweep-45``). Strict success over the last 200 s."""
    offsets = [float(o) for o in (offsets_deg if offsets_deg is not None else [offset_deg, -offset_deg])]
    _unique(conditions, "--conditions")
    _unique(offsets, "--offsets")
    _unique(seeds, "--seeds")
    parsed = [parse_condition(name) for name in conditions]
    _unique([(c.first_friction, c.second_friction) for c in parsed], "--conditions (the same frictions)")
    doc: dict[str, Any] = {
        "name": "sweep",
        "description": (
            f"snakecpg sweep: conditions {', '.join(conditions)}; start offsets (deg) "
            f"{', '.join(f'{o:+g}' for o in offsets)}; seeds {', '.join(map(str, seeds))}; {duration_s:g} s "
            f"judged (after the switch at {switch_s:g} s for a switch). Strict success over the last 200 s."
        ),
        "success": {
            "metric": "heading_error_deg_last200",
            "max": HEADING_TOLERANCE_DEG,
            "phases": "last",
            "forward": True,
            "max_error_deg": MAX_ERROR_DEG,
        },
    }
    if all(c.second_friction is None for c in parsed):
        schedules = {f"0:{c.first_friction!r}": c.name for c in parsed}
        fixed = {"duration_s": duration_s, "target_heading_deg": 0.0, "target_schedule": []}
        grid: dict[str, list[Any]] = {"friction_schedule": list(schedules), "initial_heading_deg": offsets}
        if len(offsets) == 1:  # one start heading is part of the base (as in aligned-hold)
            fixed["initial_heading_deg"] = grid.pop("initial_heading_deg")[0]
        doc["base"] = merge(base, fixed)
        doc["grid"] = {**grid, "seed": seeds}
        study = _named(doc, "sweep")
        tags = {
            r.run_id: _steering_tags(
                schedules[r.params["friction_schedule"]],
                r.params.get("initial_heading_deg", offsets[0]),
                r.params["seed"],
            )
            for r in study.runs()
        }
        return study, tags
    cases: dict[str, dict[str, Any]] = {}
    by_case: dict[str, tuple[str, float]] = {}
    for cond in parsed:
        for offset in offsets:
            cfg = steering_config(ExperimentConfig(), cond, 0, offset, duration_s, switch_s)
            name = f"{cond.name} {offset:+g}"
            by_case[name] = (cond.name, offset)
            cases[name] = {
                "duration_s": cfg.duration_s,
                "friction_schedule": [list(p) for p in cfg.friction_schedule],
                "initial_heading_deg": cfg.initial_heading_deg,
                "target_schedule": [list(p) for p in cfg.target_schedule],
            }
    doc["base"] = merge(base, {"target_heading_deg": 0.0})
    doc["grid"] = {"seed": seeds}
    doc["cases"] = cases
    study = _named(doc, "sweep")
    tags = {r.run_id: _steering_tags(*by_case[r.params["case"]], r.params["seed"]) for r in study.runs()}
    return study, tags


def _steering_tags(condition: str, offset: float, seed: int) -> dict[str, Any]:
    return {"condition": condition, "seed": seed, "offset_deg": offset, "side": 1 if offset >= 0 else -1}


def run_alias(
    study: Study,
    tags: Tags,
    folder: str | Path,
    engine: str = "local",
    jobs: int = 2,
    address: str | None = None,
    progress: Callable[[dict[str, Any], dict[str, int]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``study`` into ``folder`` (:func:`learning.study.run_study`: resumable) and return one
    result per run: its tags, run id and summary.json (None if the run left none, e.g. a worker that
    died)."""
    run_study(study, folder, engine=engine, jobs=jobs, address=address, progress=progress)
    runs = study.runs()
    return [{**tags[r.run_id], "run_id": r.run_id, "summary": read_summary(folder, r.run_id)} for r in runs]


def _phases(result: dict[str, Any]) -> list[dict[str, Any]]:
    return (result.get("summary") or {}).get("phases") or []


def judge_steering(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The results of a :func:`steering_study` in the order condition, seed, offset (each as first
    given), with each run's last-200-s error, its maximum, the speed, the final weights, success and
    strict success."""

    def rank(key: str) -> dict[Any, int]:
        order: dict[Any, int] = {}
        for r in results:
            order.setdefault(r[key], len(order))
        return order

    conditions, seeds, offsets = rank("condition"), rank("seed"), rank("offset_deg")
    results = sorted(
        results, key=lambda r: (conditions[r["condition"]], seeds[r["seed"]], offsets[r["offset_deg"]])
    )
    for r in results:
        last = (_phases(r) or [{}])[-1]
        err = last.get("heading_error_deg_last200")
        worst = last.get("max_heading_error_deg_last200")
        speed = last.get("forward_speed_mps_last200")
        r["heading_error_deg_last200"] = err
        r["max_heading_error_deg_last200"] = worst
        r["forward_speed_mps_last200"] = speed
        r["final_weights"] = last.get("final_weights", [math.nan] * 3)
        r["success"] = err is not None and err <= HEADING_TOLERANCE_DEG
        r["strict_success"] = bool(
            r["success"] and worst is not None and worst <= MAX_ERROR_DEG and speed is not None and speed > 0
        )
    return results


def format_steering(results: list[dict[str, Any]], offset_deg: float) -> str:
    """Success table of :func:`judge_steering`'s results, with 95 % Wilson intervals per condition."""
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


def reproduction_study(
    base: dict[str, Any], seeds: list[int], include_no_learning: bool = True
) -> tuple[Study, Tags]:
    """The experiment of ``snakecpg reproduce``: the config overrides ``base`` (default the paper's
    3000 s, friction 1.0 then 0.1) for every seed, plus a case with learning disabled run once (seed of
    the first). Success: every phase's last 200 s within 10 deg, moving forward."""
    _unique(seeds, "--seeds")
    doc: dict[str, Any] = {
        "name": "reproduce",
        "description": (
            f"snakecpg reproduce: seeds {', '.join(map(str, seeds))}"
            + (f", and one run of seed {seeds[0]} with learning disabled" if include_no_learning else "")
            + ". Success: mean |heading error| <= 10 deg over every phase's last 200 s, moving forward."
        ),
        "base": base,
        "grid": {"seed": seeds},
        "success": {"metric": "heading_error_deg_last200", "max": HEADING_TOLERANCE_DEG, "phases": "all"},
    }
    if include_no_learning:
        doc["cases"] = {"learning": {}, "no learning": {"seed": seeds[0], "learner": {"learning": False}}}
    study = _named(doc, "reproduce")
    tags = {
        r.run_id: {"seed": r.params["seed"], "learning": r.params.get("case") != "no learning"}
        for r in study.runs()
    }
    return study, tags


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
    w3: float | None = None,
) -> list[dict[str, Any]]:
    """For every learning run of a :func:`reproduction_study` (as :func:`run_alias` returns them):
    the policy at the end of its first phase (before the friction change) and the final one, each
    evaluated frozen at the last phase's friction (:func:`evaluate_policy`, same seed). Whether
    adapting paid shows as a higher mean reward.

    ``w3`` (a control): evaluate both policies with their w3 replaced by this value, so only the
    steering gains w1, w2 differ and the check shows what their adaptation alone is worth."""
    runs = [r for r in results if r["learning"] and len(_phases(r)) >= 2]
    tasks = []
    for r in runs:
        phases = _phases(r)
        mu = friction if friction is not None else phases[-1]["friction"]
        for which in (phases[0], phases[-1]):
            weights = list(which["final_weights"])
            if w3 is not None:
                weights[2] = float(w3)
            tasks.append((base, weights, mu, r["seed"], settle_s, seconds))
    evaluated = map_jobs(_evaluate_one, tasks, jobs)
    out = []
    for i, r in enumerate(runs):
        phases = _phases(r)
        before, after = evaluated[2 * i], evaluated[2 * i + 1]
        out.append(
            {
                "seed": r["seed"],
                "friction": tasks[2 * i][2],
                "weights_before": tasks[2 * i][1],
                "weights_after": tasks[2 * i + 1][1],
                "before": before,
                "after": after,
                "adapted_earns_more": after["mean_reward"] > before["mean_reward"],
                "w3_control": w3,
            }
        )
    return out


def format_adaptation(rows: list[dict[str, Any]]) -> str:
    """Paired table of :func:`adaptation`."""
    lines = [
        "Adaptation: the policy before the friction change and the final one, each frozen (learning off)",
        "for 300 s at the final friction after 50 s to settle, aligned start, same seed",
    ]
    w3 = rows[0].get("w3_control") if rows else None
    if w3 is not None:
        lines.append(f"Control: both with w3 set to {w3:+g}, so only the steering gains w1, w2 differ")
    lines += [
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
    if rows:
        before = sum(r["before"]["mean_reward"] for r in rows) / len(rows)
        after = sum(r["after"]["mean_reward"] for r in rows) / len(rows)
        lines.append(f"mean reward: before {before:+.3f}, after {after:+.3f}")
    k = sum(r["adapted_earns_more"] for r in rows)
    lines.append(f"adapted policy earns more: {rate_text(k, len(rows))}")
    return "\n".join(lines)


def format_reproduction(results: list[dict[str, Any]]) -> str:
    """Per-phase table of :func:`reproduction_study`'s results; success per the issue's criterion."""
    lines = [
        "Paper reproduction: per friction phase, last 200 s",
        f"{'seed':>4} {'learn':>5} {'phase':>12} {'mu':>5} {'err (deg)':>10} {'speed (m/s)':>12} "
        f"{'reward':>8} {'w1':>9} {'w2':>9} {'w3':>9}  ok",
    ]
    ok_runs = 0
    n_learning = 0
    for r in results:
        phases = _phases(r)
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
