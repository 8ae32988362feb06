"""The plants a run can have, as config overrides (docs/design-choices.md#motors-and-rolling-loss):

* ``"ideal"`` (the default config's): eq. (1)'s torque applied by ideal torque sources, wheels that
  roll without loss, the drive band [0.35, 0.65];
* ``"faithful"``: DC gear motors with a torque-speed line (a Dynamixel XL430-W250 at 11.1 V), wheels
  with rolling resistance, the drive band's top at the CPG's working edge, 0.9 (not the default: its
  steering fails the steering grid at friction 0.05 and 2, docs/results.md#the-faithful-plant-as-the-default).

``configs/ideal-plant.toml`` and ``configs/faithful-plant.toml`` hold the same overrides as TOML
(tests/test_motor.py keeps them equal).
"""

from __future__ import annotations

from typing import Any

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.config.validate import from_dict, merge, to_dict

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
