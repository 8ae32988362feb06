"""Named configs, as overrides of a config's fields: the two plants (:data:`PLANTS`) and the learners
(:data:`LEARNERS`); :data:`PRESETS` has them all by the name of their file in ``configs/``
(``snakecpg train --preset NAME``, the API's ``preset``, the page's New run form).

The plants (docs/design-choices.md#motors-and-rolling-loss):

* ``"ideal"`` (the default config's): eq. (1)'s torque applied by ideal torque sources, wheels that
  roll without loss, the drive band [0.35, 0.65];
* ``"faithful"``: DC gear motors with a torque-speed line (a Dynamixel XL430-W250 at 11.1 V), wheels
  with rolling resistance, the drive band's top at the CPG's working edge, 0.9 (not the default: its
  steering fails the steering grid at friction 0.05 and 2, docs/results.md#the-faithful-plant-as-the-default).

The learners (docs/design-choices.md#the-papers-learner-as-written):

* ``"paper-exact"``: eqs. (2)-(12) as the paper writes them, every departure of the default learner
  off (its field in the paper's form);
* ``"paper-learner"``: the default learner with w3 by eq. (8) instead of the paired rule (the
  default learner before 2026-12-17).

``configs/<name>.toml`` holds each preset's overrides as TOML (tests keep them equal).
"""

from __future__ import annotations

from typing import Any

from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict, merge, to_dict
from snakecpg.learning.learner.actor_critic import LearnerConfig

FAITHFUL_ROLLING_RESISTANCE = 0.01
"""C_rr of the faithful plant's wheels: a hard polymer wheel on a smooth hard floor
(docs/design-choices.md#motors-and-rolling-loss)."""

PLANTS: dict[str, dict[str, Any]] = {
    "ideal": {
        "system": {"model": {"wheel_rolling_resistance": 0.0}, "motor": {"kind": "ideal"}},
        "learner": {"drive_max": 0.65},
    },
    "faithful": {
        "system": {
            "model": {"wheel_rolling_resistance": FAITHFUL_ROLLING_RESISTANCE},
            "motor": {"kind": "dc"},
        },
        "learner": {"drive_max": 0.9},
    },
}
"""Each plant's overrides of a config's fields (the rest of the config is kept)."""


def with_plant(cfg: RunConfig, plant: str) -> RunConfig:
    """``cfg`` with the fields of plant ``plant`` (a key of :data:`PLANTS`) set."""
    if plant not in PLANTS:
        raise ValueError(f"plant: must be one of {', '.join(PLANTS)}, got {plant!r}")
    return from_dict(RunConfig, merge(to_dict(cfg), PLANTS[plant]))


def plant_of(cfg: RunConfig) -> str | None:
    """The name of the plant ``cfg`` has (its fields of :data:`PLANTS` all equal), or None."""
    for name in PLANTS:
        if with_plant(cfg, name) == cfg:
            return name
    return None


PAPER_EXACT: dict[str, Any] = {
    "learner": {
        "drive_rule": "paper",  # eq. (8) for w3 too
        "actor_bias_lam": LearnerConfig.lam,  # the one trace decay of eq. (7) (the value of lam)
        "actor_bias_lr": LearnerConfig.actor_lr,  # the one rate of eq. (8) (the value of actor_lr)
        "actor_delta_baseline_steps": 0.0,  # eq. (8)'s delta, no baseline
        "actor_bias_delta_baseline_steps": 0.0,
        "actor_warmup_s": 0.0,  # the actor learns from the first step
        "steering_gain_max": 0.0,  # no bound on w2 - w1, no sign prior
        "s1_clip": 180.0,  # eqs. (11)-(12)'s s1 unsaturated (|s1| <= 180 deg)
        "s1_average_steps": 1,  # the instantaneous s1
        "drive_band": False,  # eqs. (11)-(12)'s mean drives as they are
        "drive_difference_straight_through": False,  # eq. (6)'s exact gradient
        "drive_clip": False,  # eq. (10)'s draw reaches the CPG as it is
        "reward_off_target_speed": False,  # eq. (9) as written
        "critic": {"bias_feature": False},  # V from s1..s4 only
    }
}
"""The paper's learner as written (docs/design-choices.md#the-papers-learner-as-written): each
departure field of :class:`LearnerConfig` in the paper's form. Values the paper does not give (gamma,
lambda, the rates, sigma, the torque cost's weight, the critic's centres, s1's unit) keep the default
learner's."""

LEARNERS: dict[str, dict[str, Any]] = {
    "paper-exact": PAPER_EXACT,
    "paper-learner": {"learner": {"drive_rule": "paper"}},
}
"""The learner presets' overrides."""

PRESETS: dict[str, dict[str, Any]] = {
    **{f"{name}-plant": overrides for name, overrides in PLANTS.items()},
    **LEARNERS,
}
"""Every preset by the name of its file in ``configs/`` (without ``.toml``)."""


def preset_overrides(name: str) -> dict[str, Any]:
    """The overrides of preset ``name`` (a key of :data:`PRESETS`); raises :class:`ConfigError`
    naming the presets otherwise."""
    if name not in PRESETS:
        raise ConfigError(f"preset: must be one of {', '.join(PRESETS)}, got {name!r}")
    return PRESETS[name]
