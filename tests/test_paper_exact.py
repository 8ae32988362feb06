"""The paper's learner as written (issue 33): each departure of the default learner is an option whose
off state is the paper's form, the paper-exact preset switches them all off, and the shipped ablation
experiments are built from those options."""

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from snakecpg.learning.config.presets import PAPER_EXACT, PRESETS, preset_overrides
from snakecpg.learning.config.records import identity_dict
from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict, merge, to_dict
from snakecpg.learning.experiments.catalog import find_experiment
from snakecpg.learning.learner.actor_critic import DRIVE_CEILING, DRIVE_FLOOR, ActorCritic, LearnerConfig

ROOT = Path(__file__).resolve().parent.parent
PAPER = from_dict(RunConfig, PAPER_EXACT).learner


def test_every_preset_is_its_config_file():
    for name, overrides in PRESETS.items():
        assert tomllib.loads((ROOT / "configs" / f"{name}.toml").read_text()) == overrides, name
    with pytest.raises(ConfigError, match="preset: must be one of"):
        preset_overrides("paper")


def _departure_table() -> dict[str, tuple[str, str]]:
    """docs/design-choices.md's table of departures: field -> (default, paper-exact) as written."""
    text = (ROOT / "docs" / "design-choices.md").read_text()
    section = text.split("### The paper's learner as written", 1)[1].split("\n### ", 1)[0]
    rows = re.findall(
        r"^\| `learner\.([a-z0-9_.]+)` \| (`[^`]*`|\*none\*[^|]*) \| `([^`]*)` \|", section, re.M
    )
    return {
        field: (None if default.startswith("*none*") else default.strip("`"), paper)
        for field, default, paper in rows
    }


def _value(cfg: LearnerConfig, path: str):
    node = cfg
    for key in path.split("."):
        node = getattr(node, key)
    return node


def _leaves(doc: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def test_the_docs_table_lists_every_departure_with_its_default_and_paper_exact_value():
    table = _departure_table()
    assert set(table) == set(_leaves(PAPER_EXACT["learner"])), "the table and the preset name the same fields"
    default = LearnerConfig()
    for field, (default_text, paper_text) in table.items():
        for cfg, text in ((default, default_text), (PAPER, paper_text)):
            value = _value(cfg, field)
            written = None if text is None else tomllib.loads(f"v = {text}")["v"]
            assert written == value or (isinstance(value, float) and math.isclose(written, value)), field
        assert _value(default, field) != _value(PAPER, field), f"{field}: the default departs from the paper"


def _agent(**fields) -> ActorCritic:
    return ActorCritic(LearnerConfig(**fields), np.random.default_rng(0))


def test_without_the_band_and_the_clip_the_drives_are_eqs_10_to_12_as_written():
    """Far off target (s1 = 170 deg) with large weights: eqs. (11)-(12)'s means are far outside
    [0, 1] and, with neither the band nor the clip, the drawn drives are those means plus the noise."""
    s = np.array([math.radians(170.0), 1.0, 10.0, 10.0])
    agent = _agent(drive_band=False, drive_clip=False, s1_clip=180.0, s1_average_steps=1)
    agent.weights[:] = (0.05, -0.05, 0.1)
    u_l, u_r = agent.act(s)
    assert u_l == pytest.approx(0.05 * 170 + 0.6 + agent._noise[0])
    assert u_r == pytest.approx(-0.05 * 170 + 0.6 + agent._noise[1])
    clipped = _agent(drive_band=False, s1_clip=180.0, s1_average_steps=1)  # the clip alone
    clipped.weights[:] = (0.05, -0.05, 0.1)
    assert clipped.act(s) == (DRIVE_CEILING, DRIVE_FLOOR)
    banded = _agent(s1_clip=180.0, s1_average_steps=1)  # the band: its two ends, plus the noise
    banded.weights[:] = (0.05, -0.05, 0.1)
    b_l, b_r = banded.act(s)
    assert b_r == pytest.approx(banded.cfg.drive_min + banded._noise[1])


def test_the_exact_gradient_drops_the_clipped_difference_and_straight_through_keeps_it():
    """Far off target the band clips the drive difference (1.5 asked, 0.3 given): the exact gradient
    gives w1, w2 only the common part's (d mean / dw is s1 / 2 for each side's), straight-through
    the difference's too."""
    s = np.array([math.radians(170.0), 1.0, 10.0, 10.0])
    traces, shifted = {}, {}
    for through in (True, False):
        agent = _agent(drive_difference_straight_through=through, actor_warmup_s=0.0)
        agent.weights[:] = (0.05, -0.05, 0.0)
        agent.act(s)
        agent.learn(0.0, s)
        traces[through], shifted[through] = agent.actor_trace.copy(), agent._common_bounded
    g_l, g_r = agent._noise / LearnerConfig().sigma ** 2  # the same draws (seed 0) both times
    x = LearnerConfig().s1_clip
    common = 0.0 if shifted[False] else g_l + g_r  # the common part's exact gradient (0 if shifted)
    assert traces[False][:2] == pytest.approx([0.5 * common * x, 0.5 * common * x])
    diff = g_l - g_r
    assert traces[True][:2] == pytest.approx([0.5 * (common + diff) * x, 0.5 * (common - diff) * x])
    assert abs(diff) > 1.0  # the difference's part is there to be dropped


def test_one_rate_and_one_trace_make_w3_learn_like_the_steering_gains():
    """With actor_bias_lr = actor_lr and actor_bias_lam = lam (paper-exact's) the three weights share
    eq. (7)'s decay and eq. (8)'s rate."""
    agent = ActorCritic(PAPER, np.random.default_rng(0))
    assert agent._actor_lr.tolist() == [PAPER.actor_lr] * 3
    assert agent._actor_decay.tolist() == [PAPER.gamma * PAPER.lam] * 3
    assert agent.policy_input(math.radians(-179.0)) == pytest.approx(-179.0)  # unsaturated s1 (deg)


def test_paper_exact_trains_from_its_file_and_its_preset(tmp_path, snakecpg):
    out = snakecpg(
        "train", "--config", str(ROOT / "configs" / "paper-exact.toml"), "--duration", "3",
        "--runs-dir", str(tmp_path / "a"), "--quiet", "--no-plots",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    out = snakecpg(
        "train", "--preset", "paper-exact", "--duration", "3", "--runs-dir", str(tmp_path / "b"),
        "--quiet", "--no-plots",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    (a,), (b,) = (tmp_path / "a").iterdir(), (tmp_path / "b").iterdir()
    assert (a / "metrics.csv").read_bytes() == (b / "metrics.csv").read_bytes()
    out = snakecpg("train", "--preset", "paper", "--duration", "3", "--runs-dir", str(tmp_path / "c"))
    assert out.returncode == 2 and "--preset: invalid choice" in out.stderr


def test_the_new_options_at_their_defaults_leave_the_digest_and_set_change_it():
    default = identity_dict(RunConfig())
    for name in ("drive_band", "drive_difference_straight_through", "drive_clip", "drive_clip_min"):
        assert name not in default["learner"]
    paper = identity_dict(from_dict(RunConfig, PAPER_EXACT))
    assert paper["learner"]["drive_band"] is False and paper["learner"]["drive_clip"] is False


def test_the_ablations_are_built_from_the_families_paper_forms():
    """ablation-cumulative's first case is paper-exact and its last the default; leave-one-out's
    first is the default; every case of either differs from the default only in departure fields;
    the controls hold w3 (rate 0) at the band's top and at 0."""
    cumulative = find_experiment("ablation-cumulative")
    runs = cumulative.runs()
    assert len(runs) == 100
    first, last = cumulative.config(runs[0]), cumulative.config(runs[-1])
    base = to_dict(RunConfig())
    schedule = {"duration_s": 3000, "friction_schedule": [[0, 1.0], [1000, 0.1]]}
    paper_exact = from_dict(RunConfig, merge(merge(base, schedule), {**PAPER_EXACT, "seed": first.seed}))
    assert first == paper_exact
    assert last == from_dict(RunConfig, merge(base, {**schedule, "seed": last.seed}))
    departures = set(_leaves(PAPER_EXACT["learner"]))
    leave = find_experiment("ablation-leave-one-out")
    assert len(leave.runs()) == 100
    for exp in (cumulative, leave):
        for run in [r for r in exp.runs() if r.params["seed"] == 0]:  # a case's seeds share its learner
            cfg = _leaves(to_dict(exp.config(run).learner))
            changed = {k for k, v in cfg.items() if v != _leaves(to_dict(LearnerConfig()))[k]}
            assert changed <= departures, (run.run_id, changed - departures)
    controls = find_experiment("controls-w3-fixed")
    learners = [controls.config(r).learner for r in controls.runs() if r.params["seed"] == 0]
    lo, hi = LearnerConfig().w3_band
    assert sorted(le.initial_weights[2] for le in learners) == pytest.approx([0.0, hi])
    assert all(le.actor_bias_lr == 0 and le.drive_rule == "paper" for le in learners) and lo < 0.0
