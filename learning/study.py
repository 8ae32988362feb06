"""Experiments as files: a TOML file names a base config and a grid; its runs are the grid's product.

```toml
name = "paper-10-seeds"
description = "The paper's experiment on 10 seeds"
[base]                       # any config field, as in a run config (snakecpg train --config)
duration_s = 3000
friction_schedule = [[0, 1.0], [1000, 0.1]]
[grid]                       # dotted config field -> list of values; the runs are the product
seed = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
"learner.learning" = [true, false]
[cases."mu1.0 +45"]          # optional named cases: each a table of overrides, one more grid axis
friction_schedule = "0:1.0"
initial_heading_deg = 45
[cases.control]              # a case that sets a grid key runs with that value only (here: once
seed = 0                     # per combination of the other grid keys, not once per seed)
learner.learning = false
[success]                    # optional: which phase metric, which threshold (summary.json's phases)
metric = "heading_error_deg_last200"
max = 10.0
phases = "all"               # "all" phases must meet it, or only the "last"
forward = true               # and forward_speed_mps_last200 > 0 in those phases
max_error_deg = 30.0         # and max_heading_error_deg_last200 <= this (optional)
```

:func:`load_study` checks everything (unknown keys, empty grid lists, every run's config) before any
run starts, naming the field. :func:`run_study` runs the missing runs into an experiment folder
(``experiment.json`` and ``runs/<run_id>/``, each exactly as a single run writes it) and can be
resumed; :func:`study_report` gives the statistics. The shipped experiments are package data in
``learning/experiments/``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import re
import shutil
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from learning.config import ConfigError, ExperimentConfig, from_dict, identity_dict, merge, nest, to_dict

STUDY_KEYS = ("name", "description", "base", "grid", "cases", "success")
SUCCESS_KEYS = ("metric", "max", "phases", "forward", "max_error_deg")
NAME_RE = re.compile(r"^[0-9A-Za-z][0-9A-Za-z_.-]{0,63}$")
EXPERIMENT_FILE = "experiment.json"
RUNS_SUBDIR = "runs"
BOOTSTRAP_SAMPLES = 2000


@dataclass(frozen=True)
class Success:
    """Which phase metric of summary.json, which threshold, in which phases."""

    metric: str = "heading_error_deg_last200"
    max: float = 10.0
    phases: str = "all"
    """``"all"``: every phase must meet it; ``"last"``: the last one."""
    forward: bool = True
    """Also forward_speed_mps_last200 > 0 in those phases."""
    max_error_deg: float | None = None
    """Also max_heading_error_deg_last200 <= this (the strict success of the steering sweeps)."""

    def judge(self, summary: dict[str, Any]) -> bool:
        """Whether a finished run's summary meets the criterion."""
        phases = summary.get("phases") or []
        if not phases or summary.get("state") != "finished":
            return False
        for phase in phases if self.phases == "all" else phases[-1:]:
            value = phase.get(self.metric)
            if value is None or not value <= self.max:
                return False
            if self.forward and not (phase.get("forward_speed_mps_last200") or 0.0) > 0.0:
                return False
            if self.max_error_deg is not None:
                worst = phase.get("max_heading_error_deg_last200")
                if worst is None or worst > self.max_error_deg:
                    return False
        return True


@dataclass(frozen=True)
class StudyRun:
    """One run of an experiment."""

    index: int
    run_id: str
    params: dict[str, Any]
    """The grid values (dotted field -> value) and the case name (key ``case``) of this run."""
    overrides: dict[str, Any]
    """The config overrides of the run on top of the base (nested tables)."""


@dataclass(frozen=True)
class Study:
    """An experiment file, checked. See the module docstring."""

    name: str
    description: str
    base: dict[str, Any]
    grid: dict[str, list[Any]]
    cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    success: Success | None = None
    text: str = ""
    """The file as written."""

    def runs(self) -> list[StudyRun]:
        """Every run: the product of the cases (if any) and the grid lists, in file order, seeds
        varying fastest when ``seed`` is the grid's last key. A case that sets a grid key itself
        (``seed = 0`` in a control case) takes that value instead of the grid's list: it runs once
        per combination of the other grid keys."""
        case_items = list(self.cases.items()) or [("", {})]
        out = []
        for case_name, case in case_items:
            pinned = {k: v for k, v in flatten(case).items() if k in self.grid}
            keys = [k for k in self.grid if k not in pinned]
            for values in itertools.product(*(self.grid[k] for k in keys)):
                params = dict(zip(keys, values, strict=True))
                overrides = merge(case, nest(params))
                index = len(out)
                shown = {k: params[k] if k in params else pinned[k] for k in self.grid}
                tagged = {"case": case_name, **shown} if case_name else shown
                out.append(StudyRun(index, run_id_of(index, tagged), tagged, overrides))
        return out

    def config(self, run: StudyRun) -> ExperimentConfig:
        return from_dict(ExperimentConfig, merge(self.base, run.overrides))

    def digest(self) -> str:
        """A hash of every run's id and whole config: two files with the same digest run the same."""
        import hashlib

        doc = [[r.run_id, identity_dict(self.config(r))] for r in self.runs()]
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]

    def cell_of(self, run: StudyRun) -> str:
        """The run's grid cell: its params except the seed (the runs of a cell differ by seed only)."""
        parts = [f"{k}={_short(v)}" for k, v in run.params.items() if k != "seed"]
        return " ".join(parts) or "all"


def flatten(doc: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"learner": {"sigma": 0.1}} -> {"learner.sigma": 0.1} (the inverse of ``nest``)."""
    out: dict[str, Any] = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _short(value: Any) -> str:
    if isinstance(value, list | tuple):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def run_id_of(index: int, params: dict[str, Any]) -> str:
    """A readable, unique run id: the index, then the params squeezed into the run-id alphabet."""
    text = "-".join(f"{k.split('.')[-1]}{_short(v).replace('+', 'p')}" for k, v in params.items())
    slug = re.sub(r"[^0-9A-Za-z_-]+", "_", text).strip("_")
    return f"r{index:04d}-{slug}"[:64].rstrip("_-")


# ---------------------------------------------------------------------- loading
def _fail(path: str, message: str) -> ConfigError:
    return ConfigError(f"{path}: {message}")


def parse_study(doc: dict[str, Any], text: str = "") -> Study:
    """Check an experiment's TOML document (see the module docstring); ConfigError names the field."""
    if not isinstance(doc, dict):
        raise ConfigError("experiment: must be a table")
    unknown = sorted(set(doc) - set(STUDY_KEYS))
    if unknown:
        raise ConfigError(f"unknown key(s): {', '.join(unknown)} (an experiment has {', '.join(STUDY_KEYS)})")
    name = doc.get("name")
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise _fail("name", f"must be 1-64 letters, digits, '.', '_' or '-', got {name!r}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise _fail("description", "must be text")
    base = doc.get("base", {})
    if not isinstance(base, dict):
        raise _fail("base", "must be a table of config fields")
    from_dict(ExperimentConfig, base, path="base")  # ConfigError naming base.<field>
    grid_doc = doc.get("grid", {})
    if not isinstance(grid_doc, dict):
        raise _fail("grid", "must be a table: dotted config field -> list of values")
    grid: dict[str, list[Any]] = {}
    for key, values in grid_doc.items():
        if isinstance(values, dict):
            raise _fail(f"grid.{key}", 'a grid key is a dotted field name: write "learner.sigma" = [...]')
        if not isinstance(values, list) or not values:
            raise _fail(f"grid.{key}", f"must be a non-empty list of values, got {values!r}")
        for i, value in enumerate(values):
            try:
                from_dict(ExperimentConfig, merge(base, nest({key: value})))
            except ConfigError as exc:
                raise _fail(f"grid.{key}[{i}]", str(exc)) from None
        grid[key] = values
    cases_doc = doc.get("cases", {})
    if not isinstance(cases_doc, dict):
        raise _fail("cases", "must be a table of named tables of config fields")
    cases: dict[str, dict[str, Any]] = {}
    for case_name, case in cases_doc.items():
        if not isinstance(case, dict):
            raise _fail(f"cases.{case_name}", "must be a table of config fields")
        try:
            from_dict(ExperimentConfig, merge(base, case))
        except ConfigError as exc:
            raise _fail(f"cases.{case_name}", str(exc)) from None
        cases[case_name] = case
    success = None
    if "success" in doc:
        s = doc["success"]
        if not isinstance(s, dict):
            raise _fail("success", "must be a table")
        bad = sorted(set(s) - set(SUCCESS_KEYS))
        if bad:
            raise _fail("success", f"unknown key(s) {', '.join(bad)} (allowed: {', '.join(SUCCESS_KEYS)})")
        try:
            success = Success(**s)
        except TypeError as exc:
            raise _fail("success", str(exc)) from None
        if not isinstance(success.metric, str) or not success.metric:
            raise _fail("success.metric", "must name a phase metric of summary.json")
        for key in ("max", "max_error_deg"):
            value = getattr(success, key)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
            ):
                raise _fail(f"success.{key}", f"must be a finite number, got {value!r}")
        if success.phases not in ("all", "last"):
            raise _fail("success.phases", f'must be "all" or "last", got {success.phases!r}')
        if not isinstance(success.forward, bool):
            raise _fail("success.forward", "must be true or false")
    study = Study(name, description, base, grid, cases, success, text or to_toml(doc))
    runs = study.runs()
    for run in runs:  # every run's whole config, before any starts
        try:
            study.config(run)
        except ConfigError as exc:
            raise ConfigError(f"run {run.run_id}: {exc}") from None
    if len({r.run_id for r in runs}) != len(runs):  # pragma: no cover - the index makes them unique
        raise ConfigError("two runs got the same id")
    return study


def to_toml(doc: dict[str, Any]) -> str:
    """An experiment document as TOML (what :func:`parse_study` reads): top-level values, then one
    table per key (``cases`` as one table per case)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, int | float):
            return repr(v)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + "}"
        raise ConfigError(f"cannot write {v!r} as TOML")

    lines = [f"{k} = {value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for table, body in doc.items():
        if not isinstance(body, dict):
            continue
        if table == "cases":
            for case, fields in body.items():
                lines.append(f"\n[cases.{json.dumps(case)}]")
                lines.extend(f"{json.dumps(k)} = {value(v)}" for k, v in fields.items())
            continue
        lines.append(f"\n[{table}]")
        lines.extend(f"{json.dumps(k)} = {value(v)}" for k, v in body.items())
    return "\n".join(lines) + "\n"


def load_study(path: str | Path) -> Study:
    """Read and check an experiment file (ConfigError naming the field if it is malformed)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML ({exc})") from None
    return parse_study(doc, text)


def shipped_dir() -> Path:
    return Path(str(resources.files("learning") / "experiments"))


def shipped() -> dict[str, Path]:
    """The project's own experiment files (package data), by name."""
    out = {}
    for path in sorted(shipped_dir().glob("*.toml")):
        out[load_study(path).name] = path
    return out


def find_study(name_or_path: str) -> Study:
    """A shipped experiment by name, or an experiment file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_study(path)
    files = shipped()
    if name_or_path not in files:
        raise ConfigError(
            f"no shipped experiment {name_or_path!r}; choose from {', '.join(files)} or give a file"
        )
    return load_study(files[name_or_path])


def shipped_twin(study: Study) -> Study | None:
    """The shipped experiment that runs exactly ``study``'s runs (same run ids, same configs), if
    one does: ``snakecpg sweep --seeds 5`` is ``sweep-45``, and its folder is the same one."""
    digest = study.digest()
    for path in shipped().values():
        other = load_study(path)
        if other.digest() == digest:
            return other
    return None


# ---------------------------------------------------------------------- running
def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


PLOT_FILES = ("weights.png", "trajectory.png")


def run_state(run_dir: Path) -> str:
    """The run's state from its folder: finished or failed (summary.json says so), interrupted (a
    folder without a summary), or pending (no folder). A finished run whose plots are missing (killed
    while drawing them) is still finished: :func:`run_study` draws them."""
    if not run_dir.is_dir():
        return "pending"
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return "interrupted"
    return "finished" if summary.get("state") == "finished" else "failed"


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    os.replace(tmp, path)


def _run_one(task: tuple[dict[str, Any], str, str]) -> dict[str, Any]:
    """Run one experiment run into ``runs_dir/run_id`` (in a worker process). Never raises: a run
    that fails is reported failed."""
    from learning.training import train

    config_doc, runs_dir, run_id = task
    try:
        cfg = from_dict(ExperimentConfig, config_doc)
        _, summary = train(cfg, runs_dir=runs_dir, run_id=run_id)
        return {"run_id": run_id, "state": str(summary["state"]), "error": summary.get("failure")}
    except Exception as exc:  # noqa: BLE001 - a bad run must not stop the others
        return {"run_id": run_id, "state": "failed", "error": f"{type(exc).__name__}: {exc}"}


@dataclass
class StudyFolder:
    """An experiment's folder: experiment.json and runs/<run_id>/."""

    path: Path
    study: Study

    @property
    def runs_dir(self) -> Path:
        return self.path / RUNS_SUBDIR

    def states(self) -> dict[str, str]:
        return {r.run_id: run_state(self.runs_dir / r.run_id) for r in self.study.runs()}

    def write(self, states: dict[str, str], errors: dict[str, str], engine: str) -> None:
        doc_path = self.path / EXPERIMENT_FILE
        old: dict[str, Any] = {}
        if doc_path.is_file():
            try:
                old = json.loads(doc_path.read_text())
            except ValueError:
                old = {}
        runs = []
        for r in self.study.runs():
            runs.append(
                {
                    "run_id": r.run_id,
                    "params": r.params,
                    "cell": self.study.cell_of(r),
                    "state": states.get(r.run_id, "pending"),
                    "error": errors.get(r.run_id),
                }
            )
        counts = {
            s: sum(1 for r in runs if r["state"] == s)
            for s in ("pending", "finished", "failed", "interrupted")
        }
        _write_json(
            doc_path,
            {
                "name": self.study.name,
                "description": self.study.description,
                "file": self.study.text,
                "engine": engine,
                "digest": self.study.digest(),
                "created_utc": old.get("created_utc", _now()),
                "updated_utc": _now(),
                "n_runs": len(runs),
                "counts": counts,
                "success": dataclasses.asdict(self.study.success) if self.study.success else None,
                "runs": runs,
            },
        )


def local_engine(jobs: int) -> Callable[[Callable, list], Iterator[dict[str, Any]]]:
    """Runs tasks in a spawn process pool, one run per worker; results as they finish."""

    def run(fn: Callable, tasks: list) -> Iterator[dict[str, Any]]:
        if jobs <= 1:
            for task in tasks:
                yield fn(task)
            return
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs) as pool:
            yield from pool.imap_unordered(fn, tasks)

    return run


def run_study(
    study: Study,
    folder: str | Path,
    engine: str = "local",
    jobs: int = 2,
    address: str | None = None,
    progress: Callable[[dict[str, Any], dict[str, int]], None] | None = None,
) -> StudyFolder:
    """Run the experiment's runs that are not finished (or failed) yet into ``folder``; resumable:
    finished and failed runs are kept, interrupted ones are done again from the start. Returns the
    folder. ``progress(result, counts)`` is called after each run."""
    if engine not in ("local", "ray"):
        raise ConfigError(f"engine: must be local or ray, got {engine!r}")
    sf = StudyFolder(Path(folder), study)
    doc_path = sf.path / EXPERIMENT_FILE
    digest = study.digest()
    if doc_path.is_file():
        try:
            previous = json.loads(doc_path.read_text())
        except ValueError:
            previous = {}
        if previous.get("name") not in (None, study.name):
            raise ConfigError(
                f"{sf.path} holds experiment {previous.get('name')!r}, not {study.name!r}: "
                "choose another --out"
            )
        if previous.get("digest") not in (None, digest):
            raise ConfigError(
                f"{sf.path} holds another version of experiment {study.name!r} (its runs' configs "
                "differ): choose another --out, or delete the folder to start again"
            )
    sf.path.mkdir(parents=True, exist_ok=True)
    sf.runs_dir.mkdir(exist_ok=True)
    states = sf.states()
    errors: dict[str, str] = {}
    for r in study.runs():
        run_dir = sf.runs_dir / r.run_id
        if states[r.run_id] == "finished" and not all((run_dir / f).is_file() for f in PLOT_FILES):
            from learning.plots import write_plots

            write_plots(run_dir)  # it was killed while drawing them
    todo = [r for r in study.runs() if states[r.run_id] in ("pending", "interrupted")]
    for r in todo:
        if (sf.runs_dir / r.run_id).exists():
            shutil.rmtree(sf.runs_dir / r.run_id)  # an interrupted run starts again
        states[r.run_id] = "pending"
    sf.write(states, errors, engine)
    tasks = [(to_dict(study.config(r)), str(sf.runs_dir), r.run_id) for r in todo]
    if not tasks:
        return sf
    if engine == "local":
        runner = local_engine(jobs)
    else:
        from learning.ray_engine import ray_engine

        runner = ray_engine(jobs, address)
    try:
        for result in runner(_run_one, tasks):
            states[result["run_id"]] = (
                result["state"] if result["state"] in ("finished", "failed") else "failed"
            )
            if result.get("error"):
                errors[result["run_id"]] = result["error"]
            sf.write(states, errors, engine)
            if progress is not None:
                progress(result, _counts(states))
    finally:
        # What did not finish (a killed driver, Ctrl-C): a run that started is interrupted, the
        # others stay pending; running the experiment again does both.
        for run_id, st in states.items():
            if st == "pending":
                states[run_id] = run_state(sf.runs_dir / run_id)
        sf.write(states, errors, engine)
    return sf


def _counts(states: dict[str, str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for st in states.values():
        out[st] = out.get(st, 0) + 1
    return out


# ---------------------------------------------------------------------- statistics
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


def bootstrap_interval(
    values: list[float], seed: int = 0, samples: int = BOOTSTRAP_SAMPLES
) -> tuple[float, float]:
    """The 95 % percentile bootstrap interval of the mean of ``values`` (over seeds)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = rng.choice(x, size=(samples, len(x)), replace=True).mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def read_summary(folder: str | Path, run_id: str) -> dict[str, Any] | None:
    """The summary.json of the experiment's run ``run_id``, or None if it left none (not run yet,
    interrupted, or a worker that died)."""
    try:
        return json.loads((Path(folder) / RUNS_SUBDIR / run_id / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def study_report(folder: str | Path) -> dict[str, Any]:
    """Per grid cell: k of n successes (95 % Wilson interval), per phase mean heading error and forward
    speed over the finished runs (95 % bootstrap interval over seeds), final weights mean and sd."""
    folder = Path(folder)
    doc = json.loads((folder / EXPERIMENT_FILE).read_text())
    study = parse_study(tomllib.loads(doc["file"]), doc["file"])
    cells: dict[str, list[tuple[StudyRun, dict[str, Any] | None]]] = {}
    for r in study.runs():
        cells.setdefault(study.cell_of(r), []).append((r, read_summary(folder, r.run_id)))
    out_cells = []
    for cell, items in cells.items():
        done = [(r, s) for r, s in items if s is not None]
        row: dict[str, Any] = {
            "cell": cell,
            "n_runs": len(items),
            "n_done": len(done),
            "n_failed": sum(1 for _, s in done if s.get("state") != "finished"),
            "run_ids": [r.run_id for r, _ in items],
        }
        if study.success is not None:
            k = sum(1 for _, s in done if study.success.judge(s))
            lo, hi = wilson_interval(k, len(done))
            row["successes"] = k
            row["success_ci95"] = [lo, hi]
        finished = [s for _, s in done if s.get("state") == "finished" and s.get("phases")]
        phases = []
        n_phases = min((len(s["phases"]) for s in finished), default=0)
        for i in range(n_phases):
            errs = [s["phases"][i].get("heading_error_deg_last200") for s in finished]
            speeds = [s["phases"][i].get("forward_speed_mps_last200") for s in finished]
            weights = np.array([s["phases"][i]["final_weights"] for s in finished], dtype=float)
            first = finished[0]["phases"][i]
            phases.append(
                {
                    "phase": i,
                    "start_s": first.get("start_s"),
                    "end_s": first.get("end_s"),
                    "friction": first.get("friction"),
                    "heading_error_deg_mean": _mean(errs),
                    "heading_error_deg_ci95": list(bootstrap_interval(errs)),
                    "forward_speed_mps_mean": _mean(speeds),
                    "forward_speed_mps_ci95": list(bootstrap_interval(speeds)),
                    "final_weights_mean": weights.mean(axis=0).tolist(),
                    "final_weights_sd": (
                        weights.std(axis=0, ddof=1) if len(weights) > 1 else np.zeros(3)
                    ).tolist(),
                }
            )
        row["phases"] = phases
        out_cells.append(row)
    total_k = sum(c.get("successes", 0) for c in out_cells)
    total_n = sum(c["n_done"] for c in out_cells)
    return {
        "name": doc["name"],
        "n_runs": doc["n_runs"],
        "counts": _counts({r["run_id"]: r["state"] for r in doc["runs"]}),
        "success": doc.get("success"),
        "successes": total_k if study.success else None,
        "success_ci95": list(wilson_interval(total_k, total_n)) if study.success else None,
        "cells": out_cells,
    }


def _mean(values: list[float | None]) -> float | None:
    x = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(x)) if x else None


def format_report(report: dict[str, Any]) -> str:
    """The report as a text table."""
    lines = [
        f"experiment {report['name']}: {report['n_runs']} runs; "
        + ", ".join(f"{k} {v}" for k, v in sorted(report["counts"].items()))
    ]
    for c in report["cells"]:
        head = f"{c['cell']}: {c['n_done']}/{c['n_runs']} done"
        if "successes" in c:
            lo, hi = c["success_ci95"]
            head += f", success {c['successes']}/{c['n_done']} (95% CI {lo:.2f}-{hi:.2f})"
        lines.append(head)
        for p in c["phases"]:
            e_lo, e_hi = p["heading_error_deg_ci95"]
            v_lo, v_hi = p["forward_speed_mps_ci95"]
            w, sd = p["final_weights_mean"], p["final_weights_sd"]
            lines.append(
                f"  phase {p['phase']} ({p['start_s']:g}-{p['end_s']:g} s, mu {p['friction']:g}): "
                f"err {_fmt(p['heading_error_deg_mean'])} deg [{e_lo:.1f}, {e_hi:.1f}]  "
                f"speed {_fmt(p['forward_speed_mps_mean'], 3)} m/s [{v_lo:.3f}, {v_hi:.3f}]  "
                f"w " + " ".join(f"{m:+.4f}+-{s:.4f}" for m, s in zip(w, sd, strict=True))
            )
    if report.get("successes") is not None:
        lo, hi = report["success_ci95"]
        done = sum(c["n_done"] for c in report["cells"])
        lines.append(f"all: success {report['successes']}/{done} (95% CI {lo:.2f}-{hi:.2f})")
    return "\n".join(lines)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


# ---------------------------------------------------------------------- figures
FIGURES_SUBDIR = "figures"


def _band(curves: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and its 95 % band (mean +- 1.96 standard errors, over seeds) of equal-length curves."""
    x = np.vstack(curves)
    mean = x.mean(axis=0)
    half = 1.96 * x.std(axis=0, ddof=1) / math.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(mean)
    return mean, mean - half, mean + half


def _every_seed(ax: Any, t: np.ndarray, curves: list[np.ndarray], colour: str, label: str) -> None:
    """A thin line per seed, the mean (thick) and its 95 % band."""
    for c in curves:
        ax.plot(t, c, color=colour, lw=0.5, alpha=0.35)
    mean, lo, hi = _band(curves)
    ax.fill_between(t, lo, hi, color=colour, alpha=0.25, lw=0)
    ax.plot(t, mean, color=colour, lw=1.8, label=label)


def _save(fig: Any, out_dir: Path, name: str) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return f"{FIGURES_SUBDIR}/{name}"


def write_figures(folder: str | Path, points: int = 600) -> list[str]:
    """Per grid cell, into ``folder/figures/``: ``<cell>-weights.png`` (the paper's Fig. 5 for every
    seed: a thin line per seed, the mean and its 95 % band), ``<cell>-heading.png`` (|heading error|
    the same way) and ``<cell>-trajectories.png`` (every seed's head path overlaid, Fig. 6). Only
    finished runs count. Returns the files written (relative to ``folder``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from learning.run_folder import even_indices, read_metrics

    folder = Path(folder)
    doc = json.loads((folder / EXPERIMENT_FILE).read_text())
    study = parse_study(tomllib.loads(doc["file"]), doc["file"])
    out_dir = folder / FIGURES_SUBDIR
    out_dir.mkdir(exist_ok=True)
    cells: dict[str, list[StudyRun]] = {}
    for r in study.runs():
        if run_state(folder / RUNS_SUBDIR / r.run_id) == "finished":
            cells.setdefault(study.cell_of(r), []).append(r)
    written = []
    for cell, runs in cells.items():
        data = [(r, read_metrics(folder / RUNS_SUBDIR / r.run_id)) for r in runs]
        n = min(len(m["t_s"]) for _, m in data)
        if n < 2:
            continue
        idx = even_indices(n, points)
        t = data[0][1]["t_s"][idx]
        slug = re.sub(r"[^0-9A-Za-z_.-]+", "_", cell.replace("+", "p")).strip("_") or "all"
        label = f"{study.name}: {cell} ({len(data)} seeds)"

        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for ax, col, colour in zip(
            axes, ("w1", "w2", "w3"), ("tab:red", "tab:blue", "tab:green"), strict=True
        ):
            _every_seed(ax, t, [m[col][idx] for _, m in data], colour, f"{col}: mean, 95 % band")
            ax.axhline(0.0, color="0.7", lw=0.8)
            ax.set_ylabel(col)
            ax.legend(loc="best", fontsize=8)
        axes[0].set_title(f"Actor weights, every seed (cf. paper Fig. 5)\n{label}", fontsize=9)
        axes[-1].set_xlabel("time (s)")
        written.append(_save(fig, out_dir, f"{slug}-weights.png"))

        fig, ax = plt.subplots(figsize=(8, 3.5))
        curves = [np.abs(np.degrees(m["s1_rad"][idx])) for _, m in data]
        _every_seed(ax, t, curves, "tab:purple", "|heading error|: mean, 95 % band")
        ax.set_ylabel("|heading error| (deg)")
        ax.set_xlabel("time (s)")
        ax.set_title(label, fontsize=9)
        ax.legend(loc="best", fontsize=8)
        written.append(_save(fig, out_dir, f"{slug}-heading.png"))

        fig, ax = plt.subplots(figsize=(6, 6))
        for r, m in data:
            ax.plot(m["head_x_m"], m["head_y_m"], lw=0.8, label=f"seed {r.params.get('seed', '?')}")
        ax.plot([0], [0], "k.", ms=6)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"Head trajectories (cf. paper Fig. 6)\n{label}", fontsize=9)
        if len(data) <= 12:
            ax.legend(loc="best", fontsize=7)
        written.append(_save(fig, out_dir, f"{slug}-trajectories.png"))
    return written
