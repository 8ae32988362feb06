"""What a config means across versions of the project: the part of it an experiment's digest
hashes (:func:`identity_dict`, leaving out fields added later while they are at their inert value)
and the config of a recorded run (:func:`from_record`, giving a field the record predates the value
it had then). Both are importable from :mod:`snakecpg.learning.config`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.config.validate import from_dict, to_dict
from snakecpg.learning.learner.actor_critic import DRIVE_CEILING, DRIVE_FLOOR

_INERT_LEARNER_FIELDS: dict[str, Callable[[dict[str, Any]], bool]] = {
    # w3's own trace decay while it is the shared one (the same runs bit for bit)
    "actor_bias_lam": lambda le: le["actor_bias_lam"] in (None, le["lam"]),
    # w3's own delta baseline while it shares the steering gains' (None), or neither has one
    "actor_bias_delta_baseline_steps": lambda le: (
        le["actor_bias_delta_baseline_steps"] is None
        or le["actor_bias_delta_baseline_steps"] == le["actor_delta_baseline_steps"] == 0
    ),
    # w3's projection onto the drive band while off (the exact zero gradient, as before)
    "common_drive_projection": lambda le: not le["common_drive_projection"],
    # the steering gain's lower end without a bound, or at the symmetric one (bit for bit the same)
    "steering_gain_min": lambda le: (
        le["steering_gain_max"] == 0 or le["steering_gain_min"] in (None, -le["steering_gain_max"])
    ),
    # the steering gain's bound while there is none
    "steering_gain_max": lambda le: le["steering_gain_max"] == 0,
    # the drive band on, its difference's gradient passed straight through, the noisy drive clipped
    # to the CPG's working range: the learner before these were options (issue 33)
    "drive_band": lambda le: le["drive_band"] is True,
    "drive_difference_straight_through": lambda le: le["drive_difference_straight_through"] is True,
    "drive_clip": lambda le: le["drive_clip"] is True,
    "drive_clip_min": lambda le: le["drive_clip_min"] == DRIVE_FLOOR,
    "drive_clip_max": lambda le: le["drive_clip_max"] == DRIVE_CEILING,
    # w3 by eq. (8), the paper's rule, and the paired rule's settings while it is not used
    **{
        name: (lambda le: le["drive_rule"] == "paper")
        for name in ("drive_rule", "drive_dither", "drive_block_s", "drive_settle_s", "drive_rate")
    },
}
"""Learner fields added after runs existed, each with the test for its inert value (read on the
untouched config, so one field's test may read another that is left out too)."""


def identity_dict(cfg: RunConfig) -> dict[str, Any]:
    """:func:`to_dict` less the fields that were added after runs existed and that change nothing at
    their inert value: what an experiment's digest hashes, so adding such a field does not turn
    every experiment folder made before it into "another version" of its experiment. Those are the
    critic's speed basis while it is off (``learner.critic.speed_centres`` 0, and its range), the
    "capsule" wheels (``system.model.wheel_model`` and its camber), lossless wheels
    (``system.model.wheel_rolling_resistance`` 0), ideal motors (``system.motor`` with ``kind``
    "ideal") and the learner fields of
    :data:`_INERT_LEARNER_FIELDS` at their inert values."""
    doc = to_dict(cfg)
    if not doc["floor_patches"]:  # a uniform floor, as before patches existed
        del doc["floor_patches"]
    model = doc["system"]["model"]
    if model["wheel_model"] == "capsule":  # the wheels before the choice existed
        del model["wheel_model"], model["wheel_camber_deg"]
    if model["wheel_rolling_resistance"] == 0:  # wheels that roll without loss, as before
        del model["wheel_rolling_resistance"]
    if doc["system"]["motor"]["kind"] == "ideal":  # torque sources, as before motors had limits
        del doc["system"]["motor"]
    learner = doc["learner"]
    critic = learner["critic"]
    if critic["speed_centres"] == 0:
        del critic["speed_centres"], critic["speed_range_mps"]
    for name in [name for name, inert in _INERT_LEARNER_FIELDS.items() if inert(learner)]:
        del learner[name]
    return doc


RECORDED_BEFORE: dict[tuple[str, ...], Any] = {
    ("system", "model", "wheel_model"): "capsule",
    ("learner", "drive_rule"): "paper",
    ("system", "model", "wheel_rolling_resistance"): 0.0,
    ("system", "motor", "kind"): "ideal",
}
"""Fields a config.json may lack (written before they existed), with the value such a run had."""


def from_record(doc: Any) -> RunConfig:
    """The config of a run as its config.json recorded it (the document's ``config``): like
    :func:`from_dict`, except that a field the record predates takes the value it had then
    (:data:`RECORDED_BEFORE`), not today's default, so an old run replays and is drawn as it ran."""
    if isinstance(doc, dict):
        doc = json.loads(json.dumps(doc))  # a deep copy of plain data
        for path, value in RECORDED_BEFORE.items():
            node = doc
            for key in path[:-1]:
                node = node.setdefault(key, {}) if isinstance(node, dict) else None
            if isinstance(node, dict):
                node.setdefault(path[-1], value)
    return from_dict(RunConfig, doc)
