"""Experiments as files (learning/experiments/): an experiment's TOML checked before any run, the shipped
experiments, running one into a resumable experiment folder (a local process pool, and a real Ray),
a driver killed with SIGKILL mid-experiment, a failing run among good ones, and the report's
statistics and figures over seeds.

Every run is a real training run, kept tiny: 2-4 s of sim time (20 s for the killed driver's runs).
The 4-run experiment ``tiny`` (two sigmas x two seeds, a friction change at 2 s) is run once locally
and once on Ray (module fixtures) and the tests read those folders.

Slow (make test-slow): the Ray engine (starting Ray is most of 8 s) and the driver killed with its
process group mid-experiment (6 runs of 20 s). The fast set keeps resuming after an interrupted run
(in this process) and a driver killed while drawing its plots (a real SIGKILL of its group).
"""

import dataclasses
import filecmp
import itertools
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict, to_dict
from snakecpg.learning.experiments.catalog import find_experiment, shipped
from snakecpg.learning.experiments.figures import write_figures
from snakecpg.learning.experiments.reproduction import reproduction_experiment
from snakecpg.learning.experiments.running import (
    EXPERIMENT_FILE,
    RUNS_SUBDIR,
    ExperimentFolder,
    run_experiment,
    train_one,
)
from snakecpg.learning.experiments.spec import load_experiment, parse_experiment
from snakecpg.learning.experiments.stats import (
    bootstrap_interval,
    experiment_report,
    format_report,
    wilson_interval,
)
from snakecpg.learning.experiments.steering import parse_condition, steering_config, steering_experiment
from snakecpg.learning.learner.actor_critic import LearnerConfig
from snakecpg.learning.record.files import read_events, read_metrics, run_state
from snakecpg.learning.run.trainer import train

ROOT = Path(__file__).resolve().parent.parent
RUN_ID_RE = re.compile(r"^[0-9A-Za-z_-]{1,64}$")
RUN_FILES = (
    "config.json",
    "metrics.csv",
    "events.jsonl",
    "summary.json",
    "pose.bin",
    "weights.png",
    "trajectory.png",
)
"""What a single run writes (and so every run folder of an experiment holds)."""
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

TINY_TOML = """\
name = "tiny"
description = "Two sigmas x two seeds, 4 s each, friction 1.0 then 0.1 from 2 s (a test)"

[base]
duration_s = 4.0
friction_schedule = "0:1.0,2:0.1"

[base.learner]
actor_warmup_s = 1.0    # so the actor's weights move within 4 s (and differ between seeds)

[grid]
"learner.sigma" = [0.02, 0.03]
seed = [0, 1]

[success]
metric = "heading_error_deg_last200"
max = 10.0
phases = "all"
forward = true
"""

KILL_SEEDS = 6
KILL_TOML = f"""\
name = "kill"
description = "Six seeds of 20 s (about 1 s of wall time each)"

[base]
duration_s = 20.0
friction_schedule = "0:1.0"

[grid]
seed = {list(range(KILL_SEEDS))}
"""


def as_json(cfg: RunConfig) -> dict:
    """The config as config.json stores it (tuples become lists)."""
    return json.loads(json.dumps(to_dict(cfg)))


def experiment_doc(folder: Path) -> dict:
    return json.loads((folder / EXPERIMENT_FILE).read_text())


def run_dir(folder: Path, run_id: str) -> Path:
    return folder / RUNS_SUBDIR / run_id


def summary_of(folder: Path, run_id: str) -> dict:
    return json.loads((run_dir(folder, run_id) / "summary.json").read_text())


def is_complete(folder: Path, run_id: str, cfg: RunConfig) -> bool:
    """The run's summary says finished at its full duration and metrics.csv has every row."""
    summary = summary_of(folder, run_id)
    metrics = read_metrics(run_dir(folder, run_id))
    rows = round(cfg.duration_s / cfg.system.control_interval_s / cfg.log_every)
    return (
        summary["state"] == "finished"
        and summary["sim_time_s"] == pytest.approx(cfg.duration_s)
        and len(metrics["t_s"]) == rows
        and metrics["t_s"][-1] == pytest.approx(cfg.duration_s)
    )


def start_cli_run(experiment_file: Path, out: Path, log: Path) -> subprocess.Popen:
    """``snakecpg experiment run FILE --out DIR --jobs 1 --quiet`` in its own session (process group)."""
    with open(log, "wb") as fh:
        return subprocess.Popen(
            [sys.executable, "-m", "snakecpg.server.cli", "experiment", "run", str(experiment_file)]
            + ["--out", str(out), "--jobs", "1", "--quiet"],
            cwd=ROOT,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the driver's whole process group and check nothing of it is left."""
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 10.0
    while True:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return
        assert time.monotonic() < deadline, "a process of the killed driver's group is still alive"
        time.sleep(0.05)


def wait_for(predicate, proc: subprocess.Popen, log: Path, timeout_s: float = 120.0, poll_s: float = 0.02):
    """Poll ``predicate()`` until it returns something truthy, while ``proc`` is still running."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        assert proc.poll() is None, f"the driver ended (rc {proc.returncode}) early:\n{log.read_text()}"
        assert time.monotonic() < deadline, f"timed out:\n{log.read_text()}"
        time.sleep(poll_s)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("experiment") / "tiny.toml"
    path.write_text(TINY_TOML)
    return load_experiment(path)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory, tiny):
    """The tiny experiment run locally, 2 processes: its folder."""
    folder = tmp_path_factory.mktemp("local") / "tiny"
    run_experiment(tiny, folder, engine="local", jobs=2)
    return folder


# ---------------------------------------------------------------------- parsing
def test_runs_are_the_product_of_cases_and_grid_in_file_order():
    """Cases x grid lists in file order (the last key fastest); each run's config is the base, its
    case and its grid values; ids unique and in the run-id alphabet; a cell is a run's params less its
    seed."""
    cases = {
        "mu1.0 +45": {"friction_schedule": "0:1.0", "initial_heading_deg": 45.0},
        "mu0.1 -45": {"friction_schedule": "0:0.1", "initial_heading_deg": -45.0},
    }
    sigmas, seeds = [0.02, 0.03, 0.04], [0, 1]
    experiment = parse_experiment(
        {
            "name": "product",
            "base": {"duration_s": 2.0, "learner": {"lam": 0.8}},
            "grid": {"learner.sigma": sigmas, "seed": seeds},
            "cases": cases,
        }
    )
    runs = experiment.runs()
    expected = list(itertools.product(cases, sigmas, seeds))
    assert [(r.params["case"], r.params["learner.sigma"], r.params["seed"]) for r in runs] == expected
    assert [r.index for r in runs] == list(range(len(expected)))
    assert len({r.run_id for r in runs}) == len(runs)
    assert all(RUN_ID_RE.fullmatch(r.run_id) for r in runs), [r.run_id for r in runs]
    for r, (case, sigma, seed) in zip(runs, expected, strict=True):
        cfg = experiment.config(r)
        assert (cfg.learner.sigma, cfg.seed, cfg.learner.lam, cfg.duration_s) == (sigma, seed, 0.8, 2.0)
        assert cfg.initial_heading_deg == cases[case]["initial_heading_deg"]
        assert cfg.friction_schedule == ((0.0, float(cases[case]["friction_schedule"][2:])),)
    cells = {}
    for r in runs:
        cells.setdefault(experiment.cell_of(r), set()).add((r.params["case"], r.params["learner.sigma"]))
    assert len(cells) == len(cases) * len(sigmas)  # one cell per (case, sigma): the seed is dropped
    assert all(len(members) == 1 for members in cells.values())
    for cell, ((case, sigma),) in cells.items():
        assert case in cell and str(sigma) in cell and "seed" not in cell

    grid_only = parse_experiment(
        {"name": "g", "grid": {"seed": [3, 4], "learner.sigma": [0.02, 0.03]}}
    ).runs()
    assert [(r.params["seed"], r.params["learner.sigma"]) for r in grid_only] == list(
        itertools.product([3, 4], [0.02, 0.03])
    )
    single = parse_experiment({"name": "one", "base": {"seed": 7}})
    (only,) = single.runs()
    assert (
        single.config(only).seed == 7 and single.cell_of(only) == "all" and RUN_ID_RE.fullmatch(only.run_id)
    )


def test_run_ids_stay_in_their_alphabet_whatever_the_names_and_values():
    """Case names with spaces, slashes, dots and non-ASCII letters, long names and list values still
    give unique run ids of 1-64 characters of [0-9A-Za-z_-] (they are folder names)."""
    long_name = "a very long case name / with ../ slashes, dots and ü " * 3
    experiment = parse_experiment(
        {
            "name": "ids",
            "base": {"duration_s": 2.0},
            "grid": {"friction_schedule": [[[0, 1.0], [1, 0.1]], [[0, 0.1], [1, 1.0]]], "seed": [0, 1]},
            "cases": {long_name: {}, "../x": {}, "+45": {}, "-45": {}},
        }
    )
    runs = experiment.runs()
    assert len(runs) == 4 * 2 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    bad = [r.run_id for r in runs if not RUN_ID_RE.fullmatch(r.run_id)]
    assert not bad, bad


@pytest.mark.parametrize(
    "doc, field",
    [
        ({"name": "x", "gird": {"seed": [0]}}, "gird"),
        ({"name": "x", "base": {"learner": {"sigmaa": 0.1}}}, "learner.sigmaa"),
        ({"name": "x", "base": {"learner": {"sigma": -1.0}}}, "base.learner.sigma"),
        ({"name": "x", "base": "fast"}, "base"),
        ({"name": "x", "grid": {"seed": []}}, "grid.seed"),
        ({"name": "x", "grid": {"seed": 3}}, "grid.seed"),
        ({"name": "x", "grid": {"learner.sigma": [0.02, -1]}}, "grid.learner.sigma[1]"),
        ({"name": "x", "grid": {"friction_schedule": ["0:1.0", "0:0"]}}, "grid.friction_schedule[1]"),
        ({"name": "x", "grid": {"learner.sigmaa": [0.1]}}, "learner.sigmaa"),
        ({"name": "x", "grid": {"learner": {"sigma": [0.02]}}}, "grid.learner"),
        ({"name": "x", "grid": [1, 2]}, "grid"),
        ({"name": "bad name"}, "name"),
        ({"name": "-x"}, "name"),
        ({"name": "x" * 65}, "name"),
        ({"name": 3}, "name"),
        ({"description": "no name"}, "name"),
        ({"name": "x", "description": 3}, "description"),
        ({"name": "x", "success": {"metrc": "heading_error_deg_last200"}}, "metrc"),
        ({"name": "x", "success": {"phases": "some"}}, "success.phases"),
        ({"name": "x", "success": {"max": "ten"}}, "success.max"),
        ({"name": "x", "success": {"max": float("nan")}}, "success.max"),
        ({"name": "x", "success": {"max": True}}, "success.max"),
        ({"name": "x", "success": {"max_error_deg": "30"}}, "success.max_error_deg"),
        ({"name": "x", "success": {"forward": "yes"}}, "success.forward"),
        ({"name": "x", "success": {"metric": ""}}, "success.metric"),
        ({"name": "x", "success": 10.0}, "success"),
        ({"name": "x", "cases": {"a": {"frction": 1.0}}}, "cases.a"),
        ({"name": "x", "cases": {"a": {"frction": 1.0}}}, "frction"),
        ({"name": "x", "cases": {"a": 45}}, "cases.a"),
        ({"name": "x", "cases": [{"seed": 1}]}, "cases"),
    ],
)
def test_malformed_experiments_are_rejected_naming_the_field(doc, field):
    """Each malformed experiment is a ConfigError whose message names the offending field."""
    with pytest.raises(ConfigError) as err:
        parse_experiment(doc)
    assert field in str(err.value)


def test_a_combination_that_no_part_makes_invalid_is_rejected_before_any_run():
    """A grid value and a case each valid on the base but invalid together (drive_min above the
    case's drive_max) is rejected naming the run, before anything runs."""
    doc = {
        "name": "combo",
        "grid": {"learner.drive_min": [0.4, 0.55]},
        "cases": {"narrow": {"learner": {"drive_max": 0.5}}},
    }
    with pytest.raises(ConfigError) as err:
        parse_experiment(doc)
    fine = parse_experiment({**doc, "grid": {"learner.drive_min": [0.4]}}).runs()  # 0.4 < 0.5 is fine
    assert len(fine) == 1
    assert "drive_max" in str(err.value) and "run r0001" in str(err.value)


def test_errors_in_the_base_name_the_field_under_base():
    """An unknown field of the base is named base.learner.sigmaa, as every other table's field is
    (grid.learner.sigma[1], cases.a, success.max); so is each of several bad base fields."""
    with pytest.raises(ConfigError) as err:
        parse_experiment({"name": "x", "base": {"learner": {"sigmaa": 0.1}}})
    assert "base.learner.sigmaa" in str(err.value)
    with pytest.raises(ConfigError) as err:
        parse_experiment({"name": "x", "base": {"seed": "one", "duration_s": "long"}})
    assert "base.seed" in str(err.value) and "base.duration_s" in str(err.value)


def test_files_invalid_toml_or_missing_are_rejected(tmp_path):
    """load_experiment reads the file as TOML and checks it like parse_experiment; invalid TOML, a
    missing file and a malformed experiment are ConfigErrors naming the file or the field; a good
    file keeps its text (experiment.json stores it)."""
    bad = tmp_path / "broken.toml"
    bad.write_text('name = "x"\n[grid\nseed = [0]\n')
    with pytest.raises(ConfigError, match=r"broken\.toml: not valid TOML"):
        load_experiment(bad)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_experiment(tmp_path / "missing.toml")
    malformed = tmp_path / "malformed.toml"
    malformed.write_text('name = "x"\n[grid]\n"learner.sigma" = [0.02, -1]\n')
    with pytest.raises(ConfigError, match=re.escape("grid.learner.sigma[1]")):
        load_experiment(malformed)
    good = tmp_path / "good.toml"
    good.write_text(TINY_TOML)
    experiment = load_experiment(good)
    assert experiment.text == TINY_TOML and experiment.name == "tiny" and len(experiment.runs()) == 4
    assert experiment.config(experiment.runs()[0]).learner.actor_warmup_s == 1.0  # [base.learner] kept
    assert find_experiment(str(good)).runs() == experiment.runs()
    with pytest.raises(ConfigError, match="no shipped experiment 'no-such-experiment'"):
        find_experiment("no-such-experiment")


# ---------------------------------------------------------------------- the shipped experiments
def test_every_shipped_experiment_loads_and_is_listed(snakecpg):
    """The shipped experiments load, have the run counts their descriptions give, are found by
    name, and ``snakecpg experiment list`` prints each with its count."""
    expected = {
        "ablation-cumulative": 100,
        "ablation-leave-one-out": 100,
        "controls-w3-fixed": 20,
        "fig5-gamma": 60,
        "aligned-hold": 15,
        "floor-strips": 40,
        "friction-walk": 5,
        "learners-paper": 20,
        "paper-10-seeds": 10,
        "paper-faithful": 10,
        "steering-grid": 60,
        "steering-grid-faithful": 60,
        "sweep-45": 40,
    }
    files = shipped()
    assert sorted(files) == sorted(expected)
    for name, path in files.items():
        experiment = load_experiment(path)
        n = math.prod(len(v) for v in experiment.grid.values()) * max(1, len(experiment.cases))
        assert len(experiment.runs()) == n == expected[name]
        assert experiment.success is not None
        assert find_experiment(name).runs() == experiment.runs()
    out = snakecpg("experiment", "list")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    for name, n in expected.items():
        (line,) = [line for line in lines if line.split()[:1] == [name]]
        assert f"{n} runs" in line


def test_the_sweep_45_file_is_the_steering_sweep():
    """sweep-45.toml builds, run by run, exactly the configs that
    learning.experiments.steering.steering_config builds for the same (condition, seed, offset)
    (1000 s, switch at 500 s): the file is the sweep docs/results.md reports."""
    experiment = find_experiment("sweep-45")
    runs = experiment.runs()
    assert len(runs) == 40
    seen = set()
    for r in runs:
        condition, offset = r.params["case"].split(" ")
        seed = r.params["seed"]
        expected = steering_config(
            RunConfig(), parse_condition(condition), seed, float(offset), 1000.0, 500.0
        )
        assert to_dict(experiment.config(r)) == to_dict(expected), r.params
        seen.add((condition, seed, float(offset)))
    conditions = ["mu1.0", "mu0.1", "switch1.0to0.1", "switch0.1to1.0"]
    assert seen == set(itertools.product(conditions, range(5), (45.0, -45.0)))


def test_a_case_that_sets_a_grid_key_runs_once_per_other_combination():
    """A control case pinning ``seed`` (and learning off) runs once per sigma, not once per seed; its
    params show the pinned seed; the other case crosses every grid list."""
    experiment = parse_experiment(
        tomllib.loads(
            """
name = "pinned"
[grid]
"learner.sigma" = [0.02, 0.03]
seed = [0, 1, 2]
[cases.learning]
[cases.control]
seed = 7
learner.learning = false
"""
        )
    )
    runs = experiment.runs()
    learning = [r for r in runs if r.params["case"] == "learning"]
    control = [r for r in runs if r.params["case"] == "control"]
    assert [(r.params["learner.sigma"], r.params["seed"]) for r in learning] == list(
        itertools.product([0.02, 0.03], [0, 1, 2])
    )
    assert [r.params for r in control] == [
        {"case": "control", "learner.sigma": 0.02, "seed": 7},
        {"case": "control", "learner.sigma": 0.03, "seed": 7},
    ]
    for r in control:
        cfg = experiment.config(r)
        assert (cfg.seed, cfg.learner.learning, cfg.learner.sigma) == (7, False, r.params["learner.sigma"])
    assert all(experiment.config(r).learner.learning for r in learning)
    assert len({r.run_id for r in runs}) == len(runs) == 8


def test_the_commands_are_aliases_of_the_shipped_files():
    """snakecpg sweep and reproduce with the flags docs/experiments.md gives build exactly the shipped
    experiments (same run ids, same configs: the same digest), so they share their name and folder;
    other flags give their own experiment, named by its digest."""
    paper = "mu1.0,mu0.1,switch1.0to0.1,switch0.1to1.0".split(",")
    five = ["mu0.05", "mu0.2", "mu0.5", "mu1", "mu2"]
    walk = "0:1.0,500:0.3,1000:2.0,1500:0.1,2000:0.6,2500:1.0"
    cases = {
        "sweep-45": steering_experiment({}, paper, list(range(5)))[0],
        "steering-grid": steering_experiment({}, five, [0, 1, 2], offsets_deg=[45.0, -45.0, 90.0, -90.0])[0],
        "aligned-hold": steering_experiment({}, five, [0, 1, 2], offsets_deg=[0.0])[0],
        "paper-10-seeds": reproduction_experiment({}, list(range(10)), include_no_learning=False)[0],
        "friction-walk": reproduction_experiment({"friction_schedule": walk}, list(range(5)), False)[0],
    }
    for name, experiment in cases.items():
        assert experiment.name == name
        assert experiment.digest() == find_experiment(name).digest()
    own, tags = reproduction_experiment({}, list(range(5)))
    assert re.fullmatch(r"reproduce-[0-9a-f]{8}", own.name) and own.name[10:] == own.digest()[:8]
    assert len(own.runs()) == 6  # five learning seeds and one run without learning
    assert [t["learning"] for t in tags.values()] == [True] * 5 + [False]
    assert not own.config(own.runs()[-1]).learner.learning and own.config(own.runs()[-1]).seed == 0
    other, _ = steering_experiment({"learner": {"sigma": 0.05}}, paper, list(range(5)))
    assert other.name.startswith("sweep-") and other.name != "sweep-45"
    for twice in (["mu1.0", "mu1.0"], ["mu1.0", "mu1"]):
        with pytest.raises(ConfigError, match="given twice"):
            steering_experiment({}, twice, [0])


def test_a_field_added_at_its_inert_value_keeps_the_digest_and_set_otherwise_changes_it():
    """The critic's speed basis, w3's own trace decay and delta baseline and the steering gain's
    bound came after experiment folders existed: at their inert values they are left out of the
    digest, so a folder made before them still resumes; set, they make another experiment."""
    from snakecpg.learning.config.presets import with_plant
    from snakecpg.learning.config.records import identity_dict

    ideal = with_plant(RunConfig(), "ideal")
    doc = identity_dict(ideal)
    assert (
        "speed_centres" not in doc["learner"]["critic"] and "speed_range_mps" not in doc["learner"]["critic"]
    )
    # A floor without patches (floor_patches, added later) is left out as well, and so are the ideal
    # plant's motors (system.motor) and lossless wheels (system.model.wheel_rolling_resistance).
    before = {k: v for k, v in to_dict(ideal).items() if k not in ("learner", "floor_patches")}
    del before["system"]["motor"], before["system"]["model"]["wheel_rolling_resistance"]
    assert {k: v for k, v in doc.items() if k != "learner"} == before
    grid = find_experiment("aligned-hold")
    on = steering_experiment(
        {"learner": {"critic": {"speed_centres": 7}}}, ["mu0.05"], [0], offsets_deg=[0.0]
    )[0]
    off = steering_experiment({}, ["mu0.05"], [0], offsets_deg=[0.0])[0]
    assert on.digest() != off.digest() and grid.digest() != on.digest()
    assert identity_dict(on.config(on.runs()[0]))["learner"]["critic"]["speed_centres"] == 7
    lam = steering_experiment({"learner": {"actor_bias_lam": 0.95}}, ["mu0.05"], [0], offsets_deg=[0.0])[0]
    assert lam.digest() not in (off.digest(), on.digest())
    # A learner with no bound on the gain and the paper's one trace (None, or w3's lambda equal to
    # the shared one, as configs/first-model.toml writes it) hashes as it did before those fields.
    for one_trace in (None, LearnerConfig().lam):
        learner = {"actor_bias_lam": one_trace, "steering_gain_max": 0.0}
        old = identity_dict(from_dict(RunConfig, {"learner": learner}))
        assert "actor_bias_lam" not in old["learner"] and "steering_gain_max" not in old["learner"]
    assert identity_dict(RunConfig())["learner"]["steering_gain_max"] == LearnerConfig().steering_gain_max
    # The bound's lower end: hashed at 0 (the sign prior), left out where it is the symmetric one
    # (None or minus the bound: the runs before the field, bit for bit) or where there is no bound.
    assert identity_dict(RunConfig())["learner"]["steering_gain_min"] == 0.0
    g_max = LearnerConfig().steering_gain_max
    for learner in ({"steering_gain_min": None}, {"steering_gain_min": -g_max}, {"steering_gain_max": 0.0}):
        assert "steering_gain_min" not in identity_dict(from_dict(RunConfig, {"learner": learner}))["learner"]
    # w3's own delta baseline and its band projection (probes, off by default): left out while
    # inert (None; 0 where the shared one is 0 too, the same runs bit for bit; projection off),
    # hashed when set.
    doc = identity_dict(RunConfig())["learner"]
    assert "actor_bias_delta_baseline_steps" not in doc and "common_drive_projection" not in doc
    both_off = {"actor_delta_baseline_steps": 0.0, "actor_bias_delta_baseline_steps": 0.0}
    assert (
        "actor_bias_delta_baseline_steps"
        not in (identity_dict(from_dict(RunConfig, {"learner": both_off}))["learner"])
    )
    probe = {"actor_bias_delta_baseline_steps": 500.0, "common_drive_projection": True}
    doc = identity_dict(from_dict(RunConfig, {"learner": probe}))["learner"]
    assert doc["actor_bias_delta_baseline_steps"] == 500.0 and doc["common_drive_projection"] is True


# ---------------------------------------------------------------------- running locally
def test_a_local_run_writes_experiment_json_and_every_run_folder(tiny, local_run):
    """experiment.json lists the 4 runs finished with their params and cells; each run folder holds
    what a single run writes, with the run's own config (base + grid values)."""
    doc = experiment_doc(local_run)
    runs = tiny.runs()
    assert (doc["name"], doc["n_runs"], doc["engine"], doc["file"]) == ("tiny", 4, "local", TINY_TOML)
    assert doc["counts"]["finished"] == 4 and sum(doc["counts"].values()) == 4
    assert doc["success"] == dataclasses.asdict(tiny.success)
    assert [(e["run_id"], e["params"], e["cell"], e["state"], e["error"]) for e in doc["runs"]] == [
        (r.run_id, r.params, tiny.cell_of(r), "finished", None) for r in runs
    ]
    assert sorted(p.name for p in (local_run / RUNS_SUBDIR).iterdir()) == sorted(r.run_id for r in runs)
    for r in runs:
        d = run_dir(local_run, r.run_id)
        missing = [name for name in RUN_FILES if not (d / name).is_file()]
        assert not missing, (r.run_id, missing)
        config_doc = json.loads((d / "config.json").read_text())
        assert config_doc["run_id"] == r.run_id and config_doc["config"] == as_json(tiny.config(r))
        assert config_doc["config"]["learner"]["sigma"] == r.params["learner.sigma"]
        assert config_doc["seed"] == r.params["seed"]
        assert is_complete(local_run, r.run_id, tiny.config(r))
        assert run_state(d) == "finished"
    assert ExperimentFolder(local_run, tiny).states() == {r.run_id: "finished" for r in runs}


def test_each_run_is_byte_identical_to_the_same_config_run_alone(tiny, local_run, tmp_path):
    """A run in the pool writes the very metrics.csv that learning.training.train writes for
    its config in this process (and the 4 runs differ: the grid and the seeds mattered)."""
    metrics = []
    for r in tiny.runs():
        trainer, summary = train(tiny.config(r), runs_dir=tmp_path, plots=False)
        assert summary["state"] == "finished"
        ours = run_dir(local_run, r.run_id) / "metrics.csv"
        assert filecmp.cmp(ours, trainer.plant.run_dir / "metrics.csv", shallow=False), r.run_id
        assert summary["phases"] == summary_of(local_run, r.run_id)["phases"]
        metrics.append(ours.read_bytes())
    assert len(set(metrics)) == len(metrics)


def test_the_report_follows_the_runs_summaries(tiny, local_run):
    """experiment_report: one cell per sigma with both seeds done, successes as Success.judge counts them
    (with the Wilson interval), per phase means over the seeds inside their bootstrap intervals and the
    weights' sd over seeds; format_report shows each cell."""
    report = experiment_report(local_run)
    by_cell = {}
    for r in tiny.runs():
        by_cell.setdefault(tiny.cell_of(r), []).append(summary_of(local_run, r.run_id))
    assert [c["cell"] for c in report["cells"]] == list(by_cell) and len(by_cell) == 2
    assert report["counts"] == {"finished": 4} and report["n_runs"] == 4
    for cell in report["cells"]:
        summaries = by_cell[cell["cell"]]
        assert (cell["n_runs"], cell["n_done"], cell["n_failed"]) == (2, 2, 0)
        k = sum(tiny.success.judge(s) for s in summaries)
        assert cell["successes"] == k
        assert cell["success_ci95"] == list(wilson_interval(k, 2))
        assert len(cell["phases"]) == len(summaries[0]["phases"]) == 2  # friction 1.0, then 0.1 from 2 s
        for i, p in enumerate(cell["phases"]):
            assert p["friction"] == summaries[0]["phases"][i]["friction"]
            for key, metric in (
                ("heading_error_deg", "heading_error_deg_last200"),
                ("forward_speed_mps", "forward_speed_mps_last200"),
            ):
                values = [s["phases"][i][metric] for s in summaries]
                lo, hi = p[f"{key}_ci95"]
                assert p[f"{key}_mean"] == pytest.approx(np.mean(values))
                assert lo <= p[f"{key}_mean"] <= hi
                assert (lo, hi) == bootstrap_interval(values)
            weights = np.array([s["phases"][i]["final_weights"] for s in summaries])
            assert p["final_weights_mean"] == pytest.approx(weights.mean(axis=0).tolist())
            assert all(sd >= 0 for sd in p["final_weights_sd"])
            assert p["final_weights_sd"] == pytest.approx(weights.std(axis=0, ddof=1).tolist())
    total = sum(c["successes"] for c in report["cells"])
    assert report["successes"] == total and report["success_ci95"] == list(wilson_interval(total, 4))
    text = format_report(report)
    for cell in report["cells"]:
        assert f"{cell['cell']}: 2/2 done, success {cell['successes']}/2" in text
    assert text.splitlines()[0].startswith("experiment tiny: 4 runs")


def test_bootstrap_interval_brackets_the_mean():
    """The bootstrap interval of a mean lies inside the values' range and holds the mean; a single
    value is its own interval; non-finite values are left out."""
    values = [1.0, 4.0, 2.5, 9.0, 3.0]
    lo, hi = bootstrap_interval(values)
    assert min(values) <= lo <= np.mean(values) <= hi <= max(values) and lo < hi
    assert bootstrap_interval([2.0]) == (2.0, 2.0)
    assert bootstrap_interval([2.0, float("nan"), None]) == (2.0, 2.0)
    assert all(math.isnan(x) for x in bootstrap_interval([]))


def test_figures_are_three_pngs_per_cell(tiny, local_run):
    """write_figures draws weights, heading error and trajectories for each cell (all its seeds)."""
    written = write_figures(local_run)
    cells = {tiny.cell_of(r) for r in tiny.runs()}
    assert len(written) == 3 * len(cells) == len(set(written))
    for suffix in ("-weights.png", "-heading.png", "-trajectories.png"):
        assert sum(name.endswith(suffix) for name in written) == len(cells)
    for name in written:
        data = (local_run / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 1000, name


# ---------------------------------------------------------------------- resuming
def test_a_finished_experiment_is_kept_and_an_interrupted_run_alone_is_redone(tiny, local_run, tmp_path):
    """Run again into the same folder: nothing runs. A run without its summary.json (interrupted) is
    done again from the start, alone: a stray file of its folder goes, and its metrics.csv is the
    same bytes as before."""
    folder = tmp_path / "tiny"
    shutil.copytree(local_run, folder)  # copy2: the mtimes come along
    runs = tiny.runs()

    def mtimes():
        return {r.run_id: (run_dir(folder, r.run_id) / "metrics.csv").stat().st_mtime_ns for r in runs}

    before = mtimes()
    calls = []
    run_experiment(tiny, folder, jobs=2, progress=lambda result, counts: calls.append((result, counts)))
    assert calls == []
    assert mtimes() == before
    assert all(e["state"] == "finished" for e in experiment_doc(folder)["runs"])

    victim = runs[1]
    d = run_dir(folder, victim.run_id)
    old_metrics = (d / "metrics.csv").read_bytes()
    (d / "summary.json").unlink()
    (d / "stray.txt").write_text("left by a killed run")
    assert run_state(d) == "interrupted"
    assert ExperimentFolder(folder, tiny).states()[victim.run_id] == "interrupted"
    run_experiment(tiny, folder, jobs=1, progress=lambda result, counts: calls.append((result, counts)))
    assert [result["run_id"] for result, _ in calls] == [victim.run_id]
    assert calls[0][0]["state"] == "finished" and calls[0][1] == {"finished": 4}
    assert not (d / "stray.txt").exists()
    assert sorted(p.name for p in d.iterdir()) == sorted(
        p.name for p in run_dir(local_run, victim.run_id).iterdir()
    )
    assert (d / "metrics.csv").read_bytes() == old_metrics
    after = mtimes()
    assert after[victim.run_id] != before[victim.run_id]
    assert {k: v for k, v in after.items() if k != victim.run_id} == {
        k: v for k, v in before.items() if k != victim.run_id
    }
    assert experiment_doc(folder)["counts"]["finished"] == 4


def test_another_experiment_is_refused_in_the_folder(tiny, local_run, tmp_path):
    """A folder holds one experiment: another name is refused before anything changes."""
    folder = tmp_path / "tiny"
    shutil.copytree(local_run, folder)
    other_file = tmp_path / "other.toml"
    other_file.write_text(TINY_TOML.replace('name = "tiny"', 'name = "other"'))
    other = load_experiment(other_file)
    assert [r.run_id for r in other.runs()] == [r.run_id for r in tiny.runs()]
    doc_before = (folder / EXPERIMENT_FILE).read_bytes()
    with pytest.raises(ConfigError, match="'tiny'"):
        run_experiment(other, folder, jobs=1)
    assert (folder / EXPERIMENT_FILE).read_bytes() == doc_before


def test_an_edited_experiment_does_not_keep_the_old_files_runs(tiny, local_run, tmp_path, without_run_plots):
    """Running an edited experiment (same name, another base) into a folder is either refused or runs
    the edited configs: the folder never holds runs that are not its file's."""
    folder = tmp_path / "tiny"
    shutil.copytree(local_run, folder)
    edited_file = tmp_path / "edited.toml"
    edited_file.write_text(TINY_TOML.replace("duration_s = 4.0", "duration_s = 2.0"))
    edited = load_experiment(edited_file)
    assert edited.name == tiny.name and edited.text != tiny.text
    try:
        run_experiment(edited, folder, jobs=1)
    except ConfigError:
        return  # refused: fine
    assert experiment_doc(folder)["file"] == edited.text
    for r in edited.runs():
        config_doc = json.loads((run_dir(folder, r.run_id) / "config.json").read_text())
        assert config_doc["config"] == as_json(edited.config(r)), r.run_id


def test_an_unknown_engine_is_refused_before_the_folder_changes(tiny, tmp_path):
    """run_experiment(engine="slurm") is a ConfigError that leaves no experiment claiming running runs."""
    folder = tmp_path / "tiny"
    with pytest.raises(ConfigError, match="engine"):
        run_experiment(tiny, folder, engine="slurm")
    doc_path = folder / EXPERIMENT_FILE
    assert not doc_path.exists() or experiment_doc(folder)["counts"]["running"] == 0


def test_an_experiment_parsed_from_a_dict_can_be_reported(tmp_path, without_run_plots):
    """run_experiment accepts any Experiment, parse_experiment's too; its folder's report must work
    like a file's."""
    experiment = parse_experiment({"name": "from-dict", "base": {"duration_s": 2.0}, "grid": {"seed": [0]}})
    folder = tmp_path / "from-dict"
    run_experiment(experiment, folder, jobs=1)
    assert experiment_doc(folder)["counts"]["finished"] == 1
    report = experiment_report(folder)
    assert report["name"] == "from-dict" and report["cells"][0]["n_done"] == 1


# ---------------------------------------------------------------------- a killed driver
@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """``snakecpg experiment run`` of 6 runs of 20 s, SIGKILLed (its whole process group) once
    experiment.json shows 2 finished: the folder, the experiment, experiment.json and each finished run's
    summary.json mtime at the kill."""
    base = tmp_path_factory.mktemp("killed")
    experiment_file = base / "kill.toml"
    experiment_file.write_text(KILL_TOML)
    experiment = load_experiment(experiment_file)
    out = base / "kill"
    log = base / "driver.log"
    proc = start_cli_run(experiment_file, out, log)
    try:

        def two_finished():
            try:
                return experiment_doc(out)["counts"]["finished"] >= 2
            except (OSError, ValueError, KeyError):
                return False

        wait_for(two_finished, proc, log)
    finally:
        kill_group(proc)
    doc = experiment_doc(out)
    states = ExperimentFolder(out, experiment).states()
    finished = {e["run_id"] for e in doc["runs"] if e["state"] == "finished"}
    finished |= {run_id for run_id, st in states.items() if st == "finished"}
    mtimes = {run_id: (run_dir(out, run_id) / "summary.json").stat().st_mtime_ns for run_id in finished}
    return {
        "folder": out,
        "experiment": experiment,
        "doc": doc,
        "states": states,
        "finished": finished,
        "mtimes": mtimes,
    }


@pytest.mark.slow
def test_killing_the_driver_loses_no_finished_run(killed):
    """Every run experiment.json or its folder calls finished at the kill is complete (summary.json,
    every metrics.csv row); running again finishes the rest and redoes none of those."""
    folder, experiment = killed["folder"], killed["experiment"]
    configs = {r.run_id: experiment.config(r) for r in experiment.runs()}
    assert 2 <= len(killed["finished"]) < KILL_SEEDS  # killed mid-experiment
    for run_id in killed["finished"]:
        assert is_complete(folder, run_id, configs[run_id]), run_id
    calls = []
    run_experiment(experiment, folder, jobs=2, progress=lambda result, counts: calls.append(result["run_id"]))
    assert sorted(calls) == sorted(set(configs) - killed["finished"])
    doc = experiment_doc(folder)
    assert doc["counts"]["finished"] == KILL_SEEDS and doc["n_runs"] == KILL_SEEDS
    for run_id, cfg in configs.items():
        assert is_complete(folder, run_id, cfg), run_id
    for run_id, mtime in killed["mtimes"].items():
        assert (run_dir(folder, run_id) / "summary.json").stat().st_mtime_ns == mtime, run_id


@pytest.mark.slow
def test_after_a_kill_experiment_json_calls_running_only_runs_that_started(killed):
    """At the kill, a run experiment.json calls running has at least started (its folder exists), and
    with --jobs 1 there is at most one."""
    running = [e["run_id"] for e in killed["doc"]["runs"] if e["state"] == "running"]
    assert len(running) <= 1, running
    assert all(killed["states"][run_id] != "pending" for run_id in running)


@pytest.mark.slow  # 2-4 s: the fast suite keeps its 3 minutes
def test_a_run_killed_while_drawing_its_plots_is_complete_after_resuming(tmp_path):
    """Kill the driver right after a run's summary.json is complete (while it draws its plots, about
    1 s with matplotlib's import), then resume: every run folder holds everything a run writes."""
    experiment_file = tmp_path / "plots.toml"
    experiment_file.write_text('name = "plots"\n[base]\nduration_s = 2.0\n[grid]\nseed = [0]\n')
    experiment = load_experiment(experiment_file)
    (run,) = experiment.runs()
    out, log = tmp_path / "plots", tmp_path / "driver.log"
    summary_path = run_dir(out, run.run_id) / "summary.json"

    def summary_written():
        try:
            return json.loads(summary_path.read_text())["state"] == "finished"
        except (OSError, ValueError, KeyError):
            return False

    proc = start_cli_run(experiment_file, out, log)
    try:
        wait_for(summary_written, proc, log, poll_s=0.002)
    finally:
        kill_group(proc)
    run_experiment(experiment, out, jobs=1)
    d = run_dir(out, run.run_id)
    assert run_state(d) == "finished"
    missing = [name for name in RUN_FILES if not (d / name).is_file()]
    assert not missing, missing


# ---------------------------------------------------------------------- failures
def test_a_failing_run_is_marked_failed_and_the_others_go_on(tmp_path, without_run_plots):
    """A grid value the config accepts but the physics cannot take fails its run with a numerical
    fault; experiment.json and the report say failed with the reason, the other runs finish, and
    resuming keeps the failed run (it is not retried)."""
    # K_m = 1e12 (the muscle law's gain, eq. (1); any non-negative finite number passes the config)
    # makes the first control step's torques exceed MuJoCo's 1e10 bound on controls: with ideal motors
    # (a DC motor would deliver only its line) MuJoCo flags a bad control and the run fails in its
    # first 0.1 s, deterministically.
    experiment_file = tmp_path / "faulty.toml"
    experiment_file.write_text(
        'name = "faulty"\n[base]\nduration_s = 2.0\n[base.system.motor]\nkind = "ideal"\n'
        '[grid]\n"system.muscle.k_m" = [1.6, 1e12, 0.8]\n'
    )
    experiment = load_experiment(experiment_file)
    folder = tmp_path / "faulty"
    results = []
    run_experiment(experiment, folder, jobs=1, progress=lambda result, counts: results.append(result))
    good, bad, other = experiment.runs()
    assert [r["run_id"] for r in results] == [good.run_id, bad.run_id, other.run_id]
    doc = experiment_doc(folder)
    assert doc["counts"]["finished"] == 2 and doc["counts"]["failed"] == 1
    entry = {e["run_id"]: e for e in doc["runs"]}
    summary = summary_of(folder, bad.run_id)
    assert entry[bad.run_id]["state"] == "failed" == summary["state"]
    assert summary["failure"] and entry[bad.run_id]["error"] == summary["failure"]
    assert summary["sim_time_s"] < 0.5
    assert any(e["event"] == "run_failed" for e in read_events(run_dir(folder, bad.run_id)))
    assert run_state(run_dir(folder, bad.run_id)) == "failed"
    for r in (good, other):
        assert entry[r.run_id]["state"] == "finished" and entry[r.run_id]["error"] is None
        assert is_complete(folder, r.run_id, experiment.config(r))
    report = experiment_report(folder)
    cells = {c["cell"]: c for c in report["cells"]}
    assert (cells[experiment.cell_of(bad)]["n_done"], cells[experiment.cell_of(bad)]["n_failed"]) == (1, 1)
    assert cells[experiment.cell_of(bad)]["phases"] == []
    assert (
        cells[experiment.cell_of(good)]["n_failed"] == 0
        and len(cells[experiment.cell_of(good)]["phases"]) == 1
    )
    again = []
    run_experiment(experiment, folder, jobs=1, progress=lambda result, counts: again.append(result))
    assert again == []
    assert experiment_doc(folder)["counts"]["failed"] == 1


def test_a_run_whose_config_is_rejected_is_reported_failed(tmp_path):
    """train_one (what a worker runs) never raises: a config from_dict rejects comes back failed, its
    error naming the field, and no run folder is left."""
    result = train_one(({"learner": {"sigma": -1}}, str(tmp_path), "r0000-x"))
    assert result["run_id"] == "r0000-x" and result["state"] == "failed"
    assert "ConfigError" in result["error"] and "learner.sigma" in result["error"]
    assert run_state(tmp_path / "r0000-x") == "pending"


# ---------------------------------------------------------------------- Ray
@pytest.fixture(scope="module")
def ray_run(tmp_path_factory, tiny):
    """The tiny experiment on a real Ray started for it (2 CPUs), which the engine shuts down."""
    import ray

    assert not ray.is_initialized()
    folder = tmp_path_factory.mktemp("ray") / "tiny"
    try:
        run_experiment(tiny, folder, engine="ray", jobs=2)
        assert not ray.is_initialized()  # the engine shut down the Ray it started
    finally:
        if ray.is_initialized():
            ray.shutdown()
    return folder


@pytest.mark.slow
def test_the_ray_engine_gives_the_local_engines_runs(tiny, local_run, ray_run):
    """Each run's folder comes back from its Ray task (as a zip) with the same files as the local
    engine's and a byte-identical metrics.csv; the report is the same."""
    doc = experiment_doc(ray_run)
    assert doc["engine"] == "ray" and doc["counts"] == experiment_doc(local_run)["counts"]
    assert [e["state"] for e in doc["runs"]] == ["finished"] * len(tiny.runs())
    for r in tiny.runs():
        ours, theirs = run_dir(ray_run, r.run_id), run_dir(local_run, r.run_id)
        assert sorted(p.name for p in ours.iterdir()) == sorted(p.name for p in theirs.iterdir())
        assert (ours / "metrics.csv").read_bytes() == (theirs / "metrics.csv").read_bytes(), r.run_id
        assert summary_of(ray_run, r.run_id)["phases"] == summary_of(local_run, r.run_id)["phases"]
    assert experiment_report(ray_run) == experiment_report(local_run)
    assert tomllib.loads(doc["file"]) == tomllib.loads(TINY_TOML)
