"""``snakecpg ablation FOLDER``: the table of an ablation experiment on the paper's schedule (one row
per case, in the file's order): what each row's learner does over its seeds, and whether it differs
measurably from the row before (docs/results.md#what-each-change-to-the-papers-learner-buys).

Per row, over the row's finished runs (seeds), at the end of each phase (1000 s and 3000 s on the
paper's schedule):

* **hold**: how many seeds hold the heading, mean |heading error| <= 10 deg over the phase's last
  200 s while moving forward, with its 95 % Wilson interval;
* **w3** at the phase's end, **steering error** (the mean |heading error| over its last 200 s, deg)
  and **normalised regret** of that w3 on the plant's shipped landscape at the phase's friction
  (:func:`snakecpg.learning.studies.tables.table_normalised_regret`: 0 at the landscape's best, 1 at
  its worst), each the mean with its 95 % Student-t interval over seeds.

A row "differs" from the one before in a measure where the two intervals do not overlap; where
every measure's intervals overlap, the rows show **no measured difference** and are not ranked.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from snakecpg.learning.experiments.running import read_experiment, run_summary
from snakecpg.learning.experiments.stats import wilson_interval
from snakecpg.learning.studies.landscape_seeds import t_interval
from snakecpg.learning.studies.tables import table_normalised_regret, table_plant

HOLD_DEG = 10.0
"""A phase is held when its last 200 s' mean |heading error| is at most this (deg), moving forward."""
MEASURES = ("w3", "error_deg", "normalised_regret")
"""The per-phase means of a row, each with its interval."""


def _interval(values: list[float]) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its 95 % t-interval (the value itself for one seed)."""
    x = np.asarray(values, dtype=float)
    if len(x) == 1:
        return float(x[0]), float(x[0]), float(x[0])
    lo, hi = t_interval(x)
    return float(x.mean()), lo, hi


def _regret(w3: float, friction: float, plant: str) -> float:
    """The normalised regret, or NaN at a friction the plant's table does not have."""
    try:
        return table_normalised_regret(w3, friction, plant)
    except ValueError:
        return math.nan


def ablation_rows(folder: str | Path) -> list[dict[str, Any]]:
    """One row per case (grid cell) of the experiment in ``folder``, in the order of its runs: the
    case, its seeds, and per phase the hold count and interval and each of :data:`MEASURES`."""
    _, experiment = read_experiment(folder)
    cells: dict[str, list[dict[str, Any]]] = {}
    for run in experiment.runs():
        summary = run_summary(folder, run.run_id)
        cells.setdefault(experiment.cell_of(run), [])
        if summary is None or summary.get("state") != "finished":
            continue
        plant = table_plant(experiment.config(run))
        per_phase = []
        for phase in summary["phases"]:
            w3 = phase["final_weights"][2]
            err = phase["heading_error_deg_last200"]
            speed = phase["forward_speed_mps_last200"]
            per_phase.append(
                {
                    "held": err is not None and err <= HOLD_DEG and speed is not None and speed > 0,
                    "w3": w3,
                    "error_deg": err if err is not None else math.nan,
                    "normalised_regret": _regret(w3, phase["friction"], plant),
                    "end_s": phase["end_s"],
                    "friction": phase["friction"],
                }
            )
        cells[experiment.cell_of(run)].append({"seed": run.params.get("seed"), "phases": per_phase})
    rows = []
    for cell, runs in cells.items():
        row: dict[str, Any] = {"case": cell, "seeds": [r["seed"] for r in runs], "phases": []}
        for k in range(len(runs[0]["phases"]) if runs else 0):
            phases = [r["phases"][k] for r in runs]
            held = sum(p["held"] for p in phases)
            entry: dict[str, Any] = {
                "end_s": phases[0]["end_s"],
                "friction": phases[0]["friction"],
                "held": held,
                "n": len(phases),
                "held_interval": list(wilson_interval(held, len(phases))),
            }
            for name in MEASURES:
                mean, lo, hi = _interval([p[name] for p in phases])
                entry[name] = {"mean": mean, "interval": [lo, hi]}
            row["phases"].append(entry)
        rows.append(row)
    for before, row in zip(rows, rows[1:], strict=False):
        both = before["phases"] and len(before["phases"]) == len(row["phases"])
        row["differs_from_previous"] = _differences(before, row) if both else None
    return rows


def _overlap(a: list[float], b: list[float]) -> bool:
    return a[0] <= b[1] and b[0] <= a[1]


def _differences(before: dict[str, Any], row: dict[str, Any]) -> list[str]:
    """The measures (``"hold@1000"``, ``"w3@3000"`` ...) whose intervals do not overlap the row
    before's."""
    out = []
    for p, q in zip(before["phases"], row["phases"], strict=True):
        at = f"@{q['end_s']:g}"
        if not _overlap(p["held_interval"], q["held_interval"]):
            out.append("hold" + at)
        for name in MEASURES:
            if not _overlap(p[name]["interval"], q[name]["interval"]):
                out.append(name + at)
    return out


def _cell(value: dict[str, Any], digits: int) -> str:
    lo, hi = value["interval"]
    return f"{value['mean']:+.{digits}f} [{lo:+.{digits}f}, {hi:+.{digits}f}]"


def format_ablation(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table, the last column the measured differences from the row above (a
    case without finished runs yet: "not run")."""
    done = [row for row in rows if row["phases"]]
    if not done:
        return "(no finished runs)"
    ends = [f"{p['end_s']:g} s (mu {p['friction']:g})" for p in done[0]["phases"]]
    head = ["case", "seeds"]
    for end in ends:
        head += [f"hold {end}", f"w3 {end}", f"error {end} (deg)", f"normalised regret {end}"]
    head.append("against the row above")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, row in enumerate(rows):
        cells = [row["case"], str(len(row["seeds"]))]
        if not row["phases"]:
            lines.append("| " + " | ".join(cells + ["-"] * (4 * len(ends)) + ["not run"]) + " |")
            continue
        for p in row["phases"]:
            lo, hi = p["held_interval"]
            cells += [
                f"{p['held']}/{p['n']} ({lo:.2f}-{hi:.2f})",
                _cell(p["w3"], 3),
                _cell(p["error_deg"], 1).replace("+", ""),
                _cell(p["normalised_regret"], 2).replace("+", ""),
            ]
        diff = row.get("differs_from_previous") if k else None
        if diff is None:
            cells.append("")
        else:
            cells.append(", ".join(diff) if diff else "no measured difference")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
