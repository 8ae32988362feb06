"""One validation style: a bad value gets the same message whichever way it arrives (a TOML file, a
flag, an API body), and the friction range has one message wherever a friction is given.

The TOML and flag paths are the real command line's (``snakecpg train --config``, the generated
flags, :func:`build_config`); the API's is the real app's 422 (nothing is trained: the config is
refused before a run starts).
"""

import tomllib

import pytest

from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict
from snakecpg.server.cli.flags import build_config, join_negative_values
from snakecpg.server.cli.parser import make_parser

# (TOML text, the same value as a flag, the same value as an API body, the field's path)
CASES = [
    ("[learner]\nsigma = -1.0", ["--learner.sigma", "-1.0"], {"learner": {"sigma": -1.0}}),
    ('[learner]\nsigma = "abc"', ["--learner.sigma", "abc"], {"learner": {"sigma": "abc"}}),
    ("seed = 1.5", ["--seed", "1.5"], {"seed": 1.5}),
    ("seed = -1", ["--seed", "-1"], {"seed": -1}),
    ("duration_s = -5.0", ["--duration-s", "-5.0"], {"duration_s": -5.0}),
    ('friction_schedule = "0:20"', ["--friction-schedule", "0:20"], {"friction_schedule": "0:20"}),
    ('friction_schedule = "0:1,x"', ["--friction-schedule", "0:1,x"], {"friction_schedule": "0:1,x"}),
    ('[learner]\ndrive_rule = "nope"', ["--learner.drive-rule", "nope"], {"learner": {"drive_rule": "nope"}}),
    (
        '[learner]\ninitial_weights = [0.1, "x", 0.2]',
        ["--learner.initial-weights", "0.1,x,0.2"],
        {"learner": {"initial_weights": [0.1, "x", 0.2]}},
    ),
    # the paper-exact options (issue 33)
    (
        "[learner]\ndrive_clip_min = -0.1",
        ["--learner.drive-clip-min", "-0.1"],
        {"learner": {"drive_clip_min": -0.1}},
    ),
    (
        "[learner]\ndrive_clip_max = 0.1",
        ["--learner.drive-clip-max", "0.1"],
        {"learner": {"drive_clip_max": 0.1}},
    ),
    ("[learner]\ns1_clip = 0.0", ["--learner.s1-clip", "0"], {"learner": {"s1_clip": 0.0}}),
    (
        '[system.motor]\nkind = "servo"',
        ["--system.motor.kind", "servo"],
        {"system": {"motor": {"kind": "servo"}}},
    ),
    (
        "[system.motor]\nstall_torque_nm = -1.4",
        ["--system.motor.stall-torque-nm", "-1.4"],
        {"system": {"motor": {"stall_torque_nm": -1.4}}},
    ),
    ("[system.motor]\nlag_s = 5.0", ["--system.motor.lag-s", "5.0"], {"system": {"motor": {"lag_s": 5.0}}}),
    (
        "[system.model]\nwheel_rolling_resistance = 2.0",
        ["--system.model.wheel-rolling-resistance", "2.0"],
        {"system": {"model": {"wheel_rolling_resistance": 2.0}}},
    ),
    (
        'floor_patches = "disc x=1 y=2 r=-1 mu=0.5"',
        ["--floor-patches", "disc x=1 y=2 r=-1 mu=0.5"],
        {"floor_patches": "disc x=1 y=2 r=-1 mu=0.5"},
    ),
    (
        'floor_patches = "disc x=1 y=2 r=1 mu=50"',
        ["--floor-patches", "disc x=1 y=2 r=1 mu=50"],
        {"floor_patches": "disc x=1 y=2 r=1 mu=50"},
    ),
]


def from_toml(text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        from_dict(RunConfig, tomllib.loads(text))
    return str(exc.value)


def from_flags(flags: list[str]) -> str:
    args = make_parser().parse_args(join_negative_values(["train", *flags]))
    with pytest.raises(ConfigError) as exc:
        build_config(args)
    return str(exc.value)


@pytest.fixture(scope="module")
def api(app_client):
    return app_client(autostart=False)


def from_api(api, body: dict) -> str:
    r = api.post("/api/runs", json=body)
    assert r.status_code == 422, r.text
    doc = r.json()
    messages = [d["msg"] for d in doc["detail"]]
    assert all(isinstance(m, str) and m for m in messages)
    return "; ".join(messages)


@pytest.mark.parametrize(("toml", "flags", "body"), CASES, ids=[c[0].split("\n")[-1][:40] for c in CASES])
def test_a_bad_value_has_one_message_by_toml_flag_and_api(api, toml, flags, body):
    message = from_toml(toml)
    assert from_flags(flags) == message
    assert from_api(api, body) == message
    leaf = body
    while isinstance(leaf, dict):
        key, leaf = next(iter(leaf.items()))
    assert key in message  # it names the field


@pytest.mark.parametrize("name", ["drive_band", "drive_difference_straight_through", "drive_clip"])
def test_a_switch_takes_true_or_false_by_toml_and_api_and_is_a_pair_of_flags(api, name):
    """The paper-exact switches (issue 33): a value that is not a boolean is refused naming the field
    (a flag cannot spell one: it is --learner.NAME or --no-learner.NAME)."""
    message = from_toml(f'[learner]\n{name} = "maybe"')
    assert name in message and from_api(api, {"learner": {name: "maybe"}}) == message
    flag = name.replace("_", "-")
    args = make_parser().parse_args(["train", f"--no-learner.{flag}"])
    assert getattr(build_config(args).learner, name) is False


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (20.0, "friction must be in (0, 10.0], got 20.0"),
        (0.0, "friction must be in (0, 10.0], got 0.0"),
        (-1.0, "friction must be in (0, 10.0], got -1.0"),
    ],
)
def test_the_friction_range_has_one_message_everywhere(api, value, message):
    assert from_toml(f"friction_schedule = [[0, 1.0], [5, {value}]]") == f"friction_schedule[1]: {message}"
    assert (
        from_toml(f'floor_patches = "disc x=1 y=2 r=1 mu={value}"') == f"floor_patches[0].friction: {message}"
    )
    r = api.post("/api/friction", json={"value": value})
    assert r.status_code == 422 and r.json()["message"] == f"value: {message}"


@pytest.mark.parametrize(
    ("text", "field", "value"),
    [
        ("disc x=1 y=2 r=-1 mu=0.5", "radius_m", -1.0),
        ("rect x=20000 y=0 w=1 h=1 mu=0.5", "x_m", 20000.0),
        ("rect x=0 y=0 w=3000 h=1 mu=0.5", "size_x_m", 3000.0),
        ("rect x=0 y=0 w=1 h=1 angle=400 mu=0.5", "angle_deg", 400.0),
        ("disc x=1 y=2 r=1 mu=50", "friction", 50.0),
    ],
)
def test_a_patch_has_one_message_in_a_config_and_in_the_api(api, text, field, value):
    config_message = from_toml(f'floor_patches = "{text}"')
    prefix = f"floor_patches[0].{field}: "
    assert config_message.startswith(prefix)
    body = {"shape": text.split()[0], "x_m": 1.0, "y_m": 2.0, "friction": 0.5, field: value}
    r = api.post("/api/floor/patches", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["message"] == f"{field}: {config_message[len(prefix) :]}"
