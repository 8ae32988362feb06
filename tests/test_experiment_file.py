"""The experiment file format (learning/experiments/spec.py) and what moved with it: the same
ConfigError messages as the hand-written checks gave, naming the field; the same run ids and digests
for the shipped experiments and the commands' aliases; TOML written by tomli-w that reads back as the
same document; the sweep's strict success as Success.judge gives it; the run folder's and the
experiment folder's file names written only by their owners.

No run is trained here: everything is the files and the arithmetic on summaries.
"""

import ast
import dataclasses
import json
import tomllib
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from snakecpg.learning.config.presets import PLANTS
from snakecpg.learning.config.run import ConfigError
from snakecpg.learning.config.validate import merge
from snakecpg.learning.experiments import catalog, pool, reproduction, running, spec, steering
from snakecpg.learning.experiments.spec import parse_experiment, to_toml
from snakecpg.learning.record import files as run_folder

ROOT = Path(__file__).resolve().parent.parent
NAN = float("nan")
INF = float("inf")

# The messages the experiment format's hand-written checks gave, recorded before pydantic took them over.
MESSAGES = [
    (
        {"name": "x", "gird": {"seed": [0]}},
        "unknown key(s): gird (an experiment has name, description, base, grid, cases, success)",
    ),
    (
        {"name": "x", "gird": {"seed": [0]}, "zzz": 1, "aaa": 2},
        "unknown key(s): aaa, gird, zzz (an experiment has name, description, base, grid, cases, success)",
    ),
    (
        {"name": "x", "text": "hi"},
        "unknown key(s): text (an experiment has name, description, base, grid, cases, success)",
    ),
    ({"name": "x", "base": {"learner": {"sigmaa": 0.1}}}, "unknown key(s): base.learner.sigmaa"),
    ({"name": "x", "base": {"learner": {"sigma": -1.0}}}, "base.learner.sigma: out of range: -1.0"),
    ({"name": "x", "base": "fast"}, "base: must be a table of config fields"),
    ({"name": "x", "base": ["a"]}, "base: must be a table of config fields"),
    (
        {"name": "x", "base": {"seed": "one", "duration_s": "long"}},
        "base.duration_s: input should be a valid number, got 'long'; "
        "base.seed: input should be a valid integer, got 'one'",
    ),
    ({"name": "x", "grid": {"seed": []}}, "grid.seed: must be a non-empty list of values, got []"),
    ({"name": "x", "grid": {"seed": 3}}, "grid.seed: must be a non-empty list of values, got 3"),
    ({"name": "x", "grid": {"seed": (0, 1)}}, "grid.seed: must be a non-empty list of values, got (0, 1)"),
    ({"name": "x", "grid": {"seed": "0,1"}}, "grid.seed: must be a non-empty list of values, got '0,1'"),
    ({"name": "x", "grid": {"seed": None}}, "grid.seed: must be a non-empty list of values, got None"),
    (
        {"name": "x", "grid": {"learner.sigma": [0.02, -1]}},
        "grid.learner.sigma[1]: learner.sigma: out of range: -1.0",
    ),
    (
        {"name": "x", "grid": {"friction_schedule": ["0:1.0", "0:0"]}},
        "grid.friction_schedule[1]: friction_schedule[0]: friction must be in (0, 10.0], got 0.0",
    ),
    (
        {"name": "x", "grid": {"learner.sigmaa": [0.1]}},
        "grid.learner.sigmaa[0]: unknown key(s): learner.sigmaa",
    ),
    (
        {"name": "x", "grid": {"learner": {"sigma": [0.02]}}},
        'grid.learner: a grid key is a dotted field name: write "learner.sigma" = [...]',
    ),
    (
        {"name": "x", "grid": {"learner": {}}},
        'grid.learner: a grid key is a dotted field name: write "learner.sigma" = [...]',
    ),
    ({"name": "x", "grid": [1, 2]}, "grid: must be a table: dotted config field -> list of values"),
    ({"name": "x", "grid": "seed"}, "grid: must be a table: dotted config field -> list of values"),
    (
        {"name": "x", "grid": {"seed": [0], "learner.sigma": []}},
        "grid.learner.sigma: must be a non-empty list of values, got []",
    ),
    (
        {"name": "x", "grid": {"seed": [0, "a"], "learner.sigma": []}},
        "grid.seed[1]: seed: input should be a valid integer, got 'a'",
    ),
    ({"name": "bad name"}, "name: must be 1-64 letters, digits, '.', '_' or '-', got 'bad name'"),
    ({"name": "-x"}, "name: must be 1-64 letters, digits, '.', '_' or '-', got '-x'"),
    (
        {"name": "x" * 65},
        "name: must be 1-64 letters, digits, '.', '_' or '-', got '" + "x" * 65 + "'",
    ),
    ({"name": "x\n"}, "name: must be 1-64 letters, digits, '.', '_' or '-', got 'x\\n'"),
    ({"name": "é"}, "name: must be 1-64 letters, digits, '.', '_' or '-', got 'é'"),
    ({"name": ""}, "name: must be 1-64 letters, digits, '.', '_' or '-', got ''"),
    ({"name": 3}, "name: must be 1-64 letters, digits, '.', '_' or '-', got 3"),
    ({"name": None}, "name: must be 1-64 letters, digits, '.', '_' or '-', got None"),
    ({"name": True}, "name: must be 1-64 letters, digits, '.', '_' or '-', got True"),
    ({"name": ["x"]}, "name: must be 1-64 letters, digits, '.', '_' or '-', got ['x']"),
    ({"description": "no name"}, "name: must be 1-64 letters, digits, '.', '_' or '-', got None"),
    ({}, "name: must be 1-64 letters, digits, '.', '_' or '-', got None"),
    ({"name": "x", "description": 3}, "description: must be text"),
    ({"name": "x", "description": None}, "description: must be text"),
    ({"name": "x", "description": ["a"]}, "description: must be text"),
    (
        {"name": "x", "success": {"metrc": "heading_error_deg_last200"}},
        "success: unknown key(s) metrc (allowed: metric, max, phases, forward, max_error_deg)",
    ),
    (
        {"name": "x", "success": {"metrc": "a", "zz": 1, "aa": 2}},
        "success: unknown key(s) aa, metrc, zz (allowed: metric, max, phases, forward, max_error_deg)",
    ),
    ({"name": "x", "success": {"phases": "some"}}, 'success.phases: must be "all" or "last", got \'some\''),
    ({"name": "x", "success": {"phases": 3}}, 'success.phases: must be "all" or "last", got 3'),
    ({"name": "x", "success": {"phases": None}}, 'success.phases: must be "all" or "last", got None'),
    ({"name": "x", "success": {"max": "ten"}}, "success.max: must be a finite number, got 'ten'"),
    ({"name": "x", "success": {"max": NAN}}, "success.max: must be a finite number, got nan"),
    ({"name": "x", "success": {"max": INF}}, "success.max: must be a finite number, got inf"),
    ({"name": "x", "success": {"max": -INF}}, "success.max: must be a finite number, got -inf"),
    ({"name": "x", "success": {"max": True}}, "success.max: must be a finite number, got True"),
    ({"name": "x", "success": {"max": [1]}}, "success.max: must be a finite number, got [1]"),
    (
        {"name": "x", "success": {"max_error_deg": "30"}},
        "success.max_error_deg: must be a finite number, got '30'",
    ),
    (
        {"name": "x", "success": {"max_error_deg": NAN}},
        "success.max_error_deg: must be a finite number, got nan",
    ),
    (
        {"name": "x", "success": {"max_error_deg": False}},
        "success.max_error_deg: must be a finite number, got False",
    ),
    ({"name": "x", "success": {"forward": "yes"}}, "success.forward: must be true or false"),
    ({"name": "x", "success": {"forward": 1}}, "success.forward: must be true or false"),
    ({"name": "x", "success": {"forward": None}}, "success.forward: must be true or false"),
    ({"name": "x", "success": {"metric": ""}}, "success.metric: must name a phase metric of summary.json"),
    ({"name": "x", "success": {"metric": 3}}, "success.metric: must name a phase metric of summary.json"),
    ({"name": "x", "success": {"metric": None}}, "success.metric: must name a phase metric of summary.json"),
    ({"name": "x", "success": {"metric": ["a"]}}, "success.metric: must name a phase metric of summary.json"),
    (
        {"name": "x", "success": {"metric": "", "max": "ten", "phases": "x", "forward": "y"}},
        "success.metric: must name a phase metric of summary.json",
    ),
    (
        {"name": "x", "success": {"max": "ten", "phases": "x"}},
        "success.max: must be a finite number, got 'ten'",
    ),
    (
        {"name": "x", "success": {"phases": "x", "forward": "y"}},
        'success.phases: must be "all" or "last", got \'x\'',
    ),
    (
        {"name": "x", "success": {"max": "ten", "max_error_deg": "y"}},
        "success.max: must be a finite number, got 'ten'",
    ),
    ({"name": "x", "success": 10.0}, "success: must be a table"),
    ({"name": "x", "success": None}, "success: must be a table"),
    ({"name": "x", "success": []}, "success: must be a table"),
    ({"name": "x", "cases": {"a": {"frction": 1.0}}}, "cases.a: unknown key(s): frction"),
    ({"name": "x", "cases": {"a": 45}}, "cases.a: must be a table of config fields"),
    ({"name": "x", "cases": {"a": None}}, "cases.a: must be a table of config fields"),
    ({"name": "x", "cases": {"a": {}, "b": 45}}, "cases.b: must be a table of config fields"),
    (
        {"name": "x", "cases": {"a": {"seed": "x"}, "b": 45}},
        "cases.a: seed: input should be a valid integer, got 'x'",
    ),
    ({"name": "x", "cases": [{"seed": 1}]}, "cases: must be a table of named tables of config fields"),
    ({"name": "x", "cases": "a"}, "cases: must be a table of named tables of config fields"),
    (
        {
            "name": "combo",
            "grid": {"learner.drive_min": [0.4, 0.55]},
            "cases": {"narrow": {"learner": {"drive_max": 0.5}}},
        },
        "run r0001-casenarrow-drive_min0_55: learner.drive_max: out of range: 0.5",
    ),
    (
        {"name": "x", "base": {"learner": {"sigmaa": 0.1}}, "grid": {"seed": []}},
        "unknown key(s): base.learner.sigmaa",
    ),
    (
        {"name": 3, "gird": 1},
        "unknown key(s): gird (an experiment has name, description, base, grid, cases, success)",
    ),
    ({"name": 3, "description": 4}, "name: must be 1-64 letters, digits, '.', '_' or '-', got 3"),
    ({"name": "x", "description": 4, "base": "fast"}, "description: must be text"),
    ({"name": "x", "base": "fast", "grid": 1}, "base: must be a table of config fields"),
    ({"name": "x", "base": {"seed": "x"}, "grid": 1}, "base.seed: input should be a valid integer, got 'x'"),
    ({"name": "x", "grid": 1, "cases": 1}, "grid: must be a table: dotted config field -> list of values"),
    ({"name": "x", "grid": {"seed": [0, -1, "x"]}, "cases": 1}, "grid.seed[1]: seed: must be >= 0, got -1"),
    ({"name": "x", "cases": 1, "success": 1}, "cases: must be a table of named tables of config fields"),
    ({"name": "x", "cases": {"a": {"frction": 1}}, "success": 1}, "cases.a: unknown key(s): frction"),
    (
        {"name": "x", "grid": {"seed": ["x"]}, "success": {"max": "y"}},
        "grid.seed[0]: seed: input should be a valid integer, got 'x'",
    ),
    (
        {"name": "x", "base": {"seed": "x"}, "success": {"max": "y"}},
        "base.seed: input should be a valid integer, got 'x'",
    ),
    (
        {"name": "x", "grid": {"learner.sigma": [-1], "seed": []}},
        "grid.learner.sigma[0]: learner.sigma: out of range: -1.0",
    ),
    (
        {"name": "x", "grid": {"seed": [], "learner.sigma": [-1]}},
        "grid.seed: must be a non-empty list of values, got []",
    ),
    (
        {"name": "x", "grid": {"learner.sigma": [-1], "seed": 3}},
        "grid.learner.sigma[0]: learner.sigma: out of range: -1.0",
    ),
    (
        {"name": "x", "grid": {"learner.sigma": [0.1], "seed": {"a": 1}}},
        'grid.seed: a grid key is a dotted field name: write "learner.sigma" = [...]',
    ),
    (
        {"name": "x", "grid": {"seed": [0]}, "cases": {"a": {"seed": -1}}},
        "cases.a: seed: must be >= 0, got -1",
    ),
    ("not a table", "experiment: must be a table"),
    (["a"], "experiment: must be a table"),
    (None, "experiment: must be a table"),
    (3, "experiment: must be a table"),
]


@pytest.mark.parametrize("doc, message", MESSAGES)
def test_each_malformed_document_gets_the_message_it_always_got(doc, message):
    with pytest.raises(ConfigError) as err:
        parse_experiment(doc)
    assert str(err.value) == message


def test_a_success_without_a_threshold_is_refused_naming_the_field():
    """``max = None`` (only possible from Python: TOML has no null) is refused by the format itself,
    naming success.max (the hand-written checks let it through to a TOML writer's error)."""
    with pytest.raises(ConfigError, match=r"^success\.max: must be a finite number, got None$"):
        parse_experiment({"name": "x", "success": {"max": None}})


def test_the_checked_success_keeps_its_values_as_written():
    """An int threshold stays an int (experiment.json stores it as written), the defaults fill in."""
    exp = parse_experiment({"name": "x", "success": {"max": 10, "phases": "last", "max_error_deg": 30}})
    assert dataclasses.asdict(exp.success) == {
        "metric": "heading_error_deg_last200",
        "max": 10,
        "phases": "last",
        "forward": True,
        "max_error_deg": 30,
    }
    assert type(exp.success.max) is int and parse_experiment({"name": "x"}).success is None
    assert spec.EXPERIMENT_KEYS == ("name", "description", "base", "grid", "cases", "success")
    assert spec.SUCCESS_KEYS == ("metric", "max", "phases", "forward", "max_error_deg")


# ---------------------------------------------------------------------- the same runs
CAPSULE = {"system": {"model": {"wheel_model": "capsule"}}}
"""The wheels every run used before 2026-12-17 (two contacts each): with them an experiment has its
old digest, so an experiment folder made then resumes."""

PAPER_LEARNER = {"learner": {"drive_rule": "paper"}}
"""The learner every run used before 2026-12-17's drive rule (w3 by eq. (8)): with it (and the wheels
of the day) an experiment has its old digest, so an experiment folder made then resumes."""

IDEAL = PLANTS["ideal"]
"""The default plant's fields set explicitly: the same experiment, the same digest."""

SHIPPED_DIGESTS = {
    "ablation-cumulative": (100, "c2f2a7bdc2cad1f8", "f15d740b391aad28", "8a0bac41579baa0c"),
    "ablation-leave-one-out": (100, "d91343782afa07d3", "3fb656fcc757faf1", "5c7277d75cf55ab7"),
    "controls-w3-fixed": (20, "3a45b9c52efdbc04", "3a45b9c52efdbc04", "39cb323de2c64513"),
    "fig5-gamma": (60, "eb80fd63e27be0a7", "eb80fd63e27be0a7", "74a61c78fd5013b8"),
    "aligned-hold": (15, "35d1f5d567460279", "a7d2f3fe20fd5287", "f54f93af4ee92367"),
    "floor-strips": (40, "b98747151899aee9", "8bcd83b82d15c4cd", "55e8230e5b8f3280"),
    "friction-walk": (5, "17529a513389bc00", "c4af225f83471bd1", "d0fcd6d774e0c14c"),
    "learners-paper": (20, "1bdd5785c51261b9", "1bdd5785c51261b9", "74a5b9a0166f943b"),
    "paper-10-seeds": (10, "d14e840d7d3bb78a", "b02ff357fd164a0e", "074a664b85771ac7"),
    "paper-faithful": (10, "cae5aa07515d6fee", "dea379bd752fdc64", "1e170360fcbfcd4f"),
    "steering-grid": (60, "5434ecd049dbea08", "badbc9c2cbf42b1d", "518db4824de7bdd7"),
    "steering-grid-faithful": (60, "15d2d94c8c2b5777", "ba33544411cd87f3", "d1d981f93374aded"),
    "sweep-45": (40, "5db1ee10d6663fd4", "33ee54c6effd9297", "373d8eeb2e82a5ad"),
}
"""The shipped experiments' run counts and digests: as shipped, with the paper's learner (the
digests before the drive rule), and with the paper's learner and the capsule wheels (the digests
before the cambered wheels). An existing experiment folder resumes only if its digest is the same.
The default plant's fields given explicitly (:data:`IDEAL`) leave every digest as shipped."""

PAPER = ["mu1.0", "mu0.1", "switch1.0to0.1", "switch0.1to1.0"]
ALIASES = {
    "reproduce": (
        6,
        ("reproduce-a7821e43", "a7821e4366a3d34f"),
        ("reproduce-c4e29239", "c4e292395b79c63d"),
        ("reproduce-93167ede", "93167edee5122c11"),
        lambda o: reproduction.reproduction_experiment(o, list(range(5))),
    ),
    "sweep": (
        40,
        ("sweep-45", "5db1ee10d6663fd4"),
        ("sweep-33ee54c6", "33ee54c6effd9297"),
        ("sweep-373d8eeb", "373d8eeb2e82a5ad"),
        lambda o: steering.steering_experiment(o, PAPER, list(range(5))),
    ),
    "sweep-grid": (
        8,
        ("sweep-9ec3eafd", "9ec3eafd23634590"),
        ("sweep-5289c148", "5289c1485153558b"),
        ("sweep-e172620c", "e172620c735752b9"),
        lambda o: steering.steering_experiment(o, ["mu0.05", "mu2"], [0, 1], 45.0, 1000.0, 500.0, [-90, 10]),
    ),
    "sweep-switch": (
        8,
        ("sweep-e9bd8550", "e9bd8550aaf47353"),
        ("sweep-00dbc435", "00dbc4356e0bee34"),
        ("sweep-d9a3a044", "d9a3a04461a51d31"),
        lambda o: steering.steering_experiment(
            {**o, "duration_s": 1}, ["switch1.0to0.1", "mu0.5"], [0, 1], 30.0, 3.0, 2.0
        ),
    ),
    "reproduce-short": (
        2,
        ("reproduce-d13e2cdc", "d13e2cdc37d573a5"),
        ("reproduce-d22d1ff7", "d22d1ff7b5fbbf91"),
        ("reproduce-49eeecbc", "49eeecbc8608a465"),
        lambda o: reproduction.reproduction_experiment({**o, "friction_schedule": [[0, 1.0], [3, 0.1]]}, [0]),
    ),
}
"""The commands' experiments (reproduce, sweep with its two kinds of grid): run count, then (name,
digest) as they are, with the paper's learner, and with the paper's learner and the capsule wheels.
``sweep --seeds 5`` is the shipped sweep-45 as it is; otherwise it is an experiment of its own."""


def with_base(experiment, overrides):
    doc = tomllib.loads(experiment.text)
    doc["base"] = merge(doc.get("base", {}), overrides)
    return parse_experiment(doc)


def test_the_shipped_experiments_keep_their_runs_and_digests():
    files = catalog.shipped()
    found = {}
    for name in files:
        exp = catalog.find_experiment(name)
        found[name] = (
            len(exp.runs()),
            exp.digest(),
            with_base(exp, PAPER_LEARNER).digest(),
            with_base(exp, merge(PAPER_LEARNER, CAPSULE)).digest(),
        )
        if "faithful" not in name:  # the ideal plant's fields are the default's
            assert with_base(exp, IDEAL).digest() == exp.digest(), name
    assert found == SHIPPED_DIGESTS


@pytest.mark.parametrize("name", ALIASES)
def test_the_commands_experiments_keep_their_names_runs_and_digests(name):
    n_runs, default, paper, capsule = ALIASES[name][:4]
    for overrides, expected in (
        ({}, default),
        (PAPER_LEARNER, paper),
        (merge(PAPER_LEARNER, CAPSULE), capsule),
    ):
        exp, tags = ALIASES[name][4](overrides)
        assert (exp.name, exp.digest()) == expected and len(exp.runs()) == n_runs
        assert list(tags) == [r.run_id for r in exp.runs()]


def _as_json(value):
    return json.loads(json.dumps(value))


@pytest.mark.parametrize("name", [*SHIPPED_DIGESTS, *ALIASES])
def test_toml_written_by_tomli_w_reads_back_as_the_same_document(name):
    """Every shipped experiment's document and every command's (its text is written by to_toml):
    written as TOML and read back it is the same document, which is the same experiment."""
    exp = catalog.find_experiment(name) if name in SHIPPED_DIGESTS else ALIASES[name][4]({})[0]
    doc = tomllib.loads(exp.text)
    assert tomllib.loads(to_toml(doc)) == doc
    fields = {k: _as_json(v) for k, v in exp.model_dump().items() if k != "success"}
    again = parse_experiment(tomllib.loads(to_toml(doc)))
    assert {k: _as_json(v) for k, v in again.model_dump().items() if k != "success"} == fields
    assert again.success == exp.success and again.digest() == exp.digest()
    assert [r.run_id for r in again.runs()] == [r.run_id for r in exp.runs()]


def test_to_toml_writes_what_parse_reads_including_tuples_and_nested_cases():
    doc = {
        "name": "t",
        "description": 'quotes " and\nnewlines',
        "base": {"friction_schedule": ((0, 1.0), (3, 0.1)), "learner": {"sigma": 1e-05}},
        "grid": {"learner.sigma": [0.02, 0.03], "seed": [0, 1]},
        "cases": {"no learning": {"seed": 0, "learner": {"learning": False}}, "a b": {}},
        "success": {"metric": "heading_error_deg_last200", "max": 10},
    }
    assert tomllib.loads(to_toml(doc)) == _as_json(doc)
    assert parse_experiment(doc).text == to_toml(doc)


# ---------------------------------------------------------------------- one criterion
def _old_strict(last: dict) -> bool:
    """The sweep table's strict success as the sweep computed it by hand before Success.judge."""
    err = last.get("heading_error_deg_last200")
    worst = last.get("max_heading_error_deg_last200")
    speed = last.get("forward_speed_mps_last200")
    ok = err is not None and err <= steering.HEADING_TOLERANCE_DEG
    return bool(
        ok and worst is not None and worst <= steering.MAX_ERROR_DEG and speed is not None and speed > 0
    )


def _old_phase_ok(p: dict) -> bool:
    """The reproduction table's per-phase ok as the sweep computed it by hand before Success.judge."""
    err, speed = p["heading_error_deg_last200"], p["forward_speed_mps_last200"]
    return err is not None and err <= reproduction.HEADING_TOLERANCE_DEG and speed is not None and speed > 0


maybe = st.one_of(st.none(), st.floats(min_value=-5.0, max_value=80.0))
phase = st.fixed_dictionaries(
    {
        "heading_error_deg_last200": maybe,
        "max_heading_error_deg_last200": maybe,
        "forward_speed_mps_last200": st.one_of(st.none(), st.floats(min_value=-1.0, max_value=2.0)),
        "final_weights": st.just([0.0, 0.0, 0.0]),
    }
)
EDGES = [10.0, 10.000001, 30.0, 30.000001, 0.0, -0.0, None]


@given(st.lists(phase, min_size=1, max_size=3), st.sampled_from(EDGES), st.sampled_from(EDGES))
def test_the_sweep_strict_success_is_success_judge_on_every_finished_run(phases, err, worst):
    """judge_steering's strict success is STRICT_SUCCESS.judge (the experiment report's count), and
    on a finished run it is what the hand-written formula gave, thresholds included."""
    phases[-1] = {**phases[-1], "heading_error_deg_last200": err, "max_heading_error_deg_last200": worst}
    summary = {"state": "finished", "phases": phases}
    (row,) = steering.judge_steering([{"condition": "c", "seed": 0, "offset_deg": 45.0, "summary": summary}])
    assert row["strict_success"] == _old_strict(phases[-1]) == steering.STRICT_SUCCESS.judge(summary)
    assert row["success"] == (err is not None and err <= 10.0)
    for p in phases:
        assert reproduction.PAPER_SUCCESS.meets(p) == _old_phase_ok(p)


def test_a_run_without_a_finished_summary_is_no_strict_success():
    """A run that left no summary, or failed: not a strict success (as the experiment report counts
    it; the hand-written formula looked at a failed run's last phase alone)."""
    good = {
        "heading_error_deg_last200": 1.0,
        "max_heading_error_deg_last200": 2.0,
        "forward_speed_mps_last200": 0.5,
    }
    rows = steering.judge_steering(
        [
            {"condition": "c", "seed": 0, "offset_deg": 45.0, "summary": None},
            {
                "condition": "c",
                "seed": 1,
                "offset_deg": 45.0,
                "summary": {"state": "failed", "phases": [good]},
            },
            {
                "condition": "c",
                "seed": 2,
                "offset_deg": 45.0,
                "summary": {"state": "finished", "phases": [good]},
            },
        ]
    )
    assert [r["strict_success"] for r in rows] == [False, False, True]
    assert [r["success"] for r in rows] == [False, True, True]


def test_the_sweep_experiments_carry_the_strict_criterion():
    exp, _ = steering.steering_experiment({}, ["mu0.05", "mu2"], [0], offsets_deg=[45.0])
    assert exp.success == steering.STRICT_SUCCESS
    assert catalog.find_experiment("sweep-45").success == steering.STRICT_SUCCESS


# ---------------------------------------------------------------------- one pool
def _square(x: int) -> int:
    return x * x


def test_the_pool_gives_results_in_order_or_as_they_finish():
    assert pool.map_jobs(_square, [1, 2, 3], 1) == [1, 4, 9]
    assert list(pool.map_jobs_unordered(_square, [1, 2, 3], 1)) == [1, 4, 9]
    assert sorted(pool.map_jobs_unordered(_square, [1, 2, 3, 4], 2)) == [1, 4, 9, 16]


# ---------------------------------------------------------------------- one owner per name
RUN_FOLDER_NAMES = {
    "floor.csv",
    "config.json",
    "metrics.csv",
    "events.jsonl",
    "summary.json",
    "pose.bin",
    "motoneurons.bin",
    "weights.png",
    "trajectory.png",
}
EXPERIMENT_FOLDER_NAMES = {"experiment.json", "runs", "figures"}


def _string_constants(path: Path) -> set[str]:
    """The string literals of a module's code (not its docstrings)."""
    tree = ast.parse(path.read_text())
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
    }


def test_each_folder_name_is_written_by_its_owner_only():
    """record/files.py owns the run folder's file names, experiments/running.py the experiment
    folder's: no other module of learning/ writes them (``runs`` and ``figures`` are also keys of
    experiment.json and of the report, so only experiment.json is looked for)."""
    owners = {"record/files.py": RUN_FOLDER_NAMES, "experiments/running.py": {"experiment.json"}}
    for path in sorted((ROOT / "learning").rglob("*.py")):
        rel = path.relative_to(ROOT / "learning").as_posix()
        for owner, names in owners.items():
            if rel != owner:
                assert not _string_constants(path) & names, (rel, _string_constants(path) & names)
    assert set(run_folder.RUN_FILES) == RUN_FOLDER_NAMES
    assert {running.EXPERIMENT_FILE, running.RUNS_SUBDIR, running.FIGURES_SUBDIR} == EXPERIMENT_FOLDER_NAMES
