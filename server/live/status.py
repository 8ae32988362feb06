"""What the training worker reports to other threads, as typed models: the live status and the curves.

The worker fills a :class:`Status` (:func:`status_of`) after every command and control step;
``GET /api/status`` declares it as its response model (so it is in ``/openapi.json``) and the page
renders it. The :class:`Curves` (:func:`curves_of`) are the worker's downsampled history of the run,
for the page's plots.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from snakecpg.learning.run.states import RunState
from snakecpg.learning.studies.tables import best_w3_at, table_plant

if TYPE_CHECKING:
    from snakecpg.learning.run.step import StepRecord
    from snakecpg.learning.run.trainer import Trainer
    from snakecpg.server.live.history import DownsampledHistory
    from snakecpg.server.live.pacing import Pacer


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True)


class Weights(_Frozen):
    """The actor's weights, eqs. (11)-(12): u-bar_LN = w1 s1 + w3 + 0.5, u-bar_RN = w2 s1 + w3 + 0.5."""

    w1: float
    w2: float
    w3: float


class Features(_Frozen):
    """The features eqs. (13)-(16) after the last control step."""

    s1_deg: float = Field(description="heading error (deg), positive to the left of the target")
    s2_rad: float = Field(description="summed |joint angle| (rad)")
    s3: float = Field(description="summed left motoneuron output")
    s4: float = Field(description="summed right motoneuron output")


class FrictionChange(_Frozen):
    """A friction change asked for by a user."""

    value: float = Field(description="the new friction coefficient")
    applies_at_s: float = Field(description="sim time (s) of the control step the change applies at")
    source: str = Field(description='who asked: "api" (the page, a script) or "replay of ..."')
    applied: bool = Field(description="true once that step has begun; false while the run is paused")
    latency_ms: float | None = Field(None, description="wall time from the request to the physics change")
    applied_monotonic_s: float | None = Field(
        None,
        description="the server's time.perf_counter() (CLOCK_MONOTONIC on Linux) when the change reached "
        "the physics: lets a client on the same machine measure the latency from its own send time",
    )


class FloorPatch(_Frozen):
    """One patch of the live run's floor (sim/floor.py's Patch, with its id)."""

    id: int = Field(description="the patch's id in this run (its order: the last added wins)")
    shape: str = Field(description='"rect" or "disc"')
    x_m: float
    y_m: float
    size_x_m: float = Field(description="a rectangle's length along its own x axis (m)")
    size_y_m: float = Field(description="a rectangle's length along its own y axis (m)")
    angle_deg: float = Field(description="a rectangle's rotation (deg, counter-clockwise)")
    radius_m: float = Field(description="a disc's radius (m)")
    friction: float


class FloorView:
    """The live run's floor as the status shows it: its patches as :class:`FloorPatch` es, rebuilt
    only when the floor changes (building 64 of them after every step would cost about a
    millisecond a step)."""

    def __init__(self) -> None:
        self._key: tuple[str, int] | None = None
        self._patches: list[FloorPatch] = []

    def of(self, trainer: Trainer | None) -> list[FloorPatch]:
        """The patches of ``trainer``'s floor now ([] without a run)."""
        if trainer is None:
            return []
        floor = trainer.plant.floor
        key = (trainer.plant.run_id, floor.version)
        if key != self._key:
            self._key = key
            self._patches = [FloorPatch.model_construct(**p) for p in floor.snapshot()]
        return self._patches


class Status(_Frozen):
    """The live run, as the worker last saw it (between two control steps)."""

    run_id: str | None = Field(None, description="the live run's id; null before the first run")
    state: RunState = RunState.IDLE
    sim_time_s: float = 0.0
    duration_s: float | None = None
    friction: float | None = None
    target_heading_deg: float | None = None
    speed: str = Field("x1", description='pacing: "x1" (real time), "x10", ..., or "max"')
    speed_factor: float | None = Field(1.0, description="sim seconds per wall second; null for max")
    weights: Weights | None = None
    features: Features | None = None
    heading_deg: float | None = Field(None, description="the body's heading (deg from +x)")
    reward: float | None = Field(None, description="reward eq. (9) of the last control step")
    td_error: float | None = Field(None, description="TD error eq. (2) of the last control step")
    failure: str | None = Field(None, description="why the run failed")
    error: str | None = Field(None, description="a problem of the server's (e.g. a run that could not start)")
    last_friction_change: FrictionChange | None = None
    seed: int | None = None
    real_time_factor: float = Field(0.0, description="sim seconds per wall second over the last 2 s")
    viewers: int = Field(0, description="browsers connected to the 3D view")
    # A plain [] (pydantic copies it), not a default factory: model_construct, after every step,
    # inspects a missing field's factory (0.1 ms a call, against 3 us).
    floor: list[FloorPatch] = Field(
        [], description="the floor's patches now, in the order added ([]: uniform)"
    )
    floor_version: int = Field(0, description="counts the floor's changes in this run")
    head_friction: float | None = Field(None, description="the friction under the head now")


CURVE_COLUMNS = (
    "t_s",
    "w1",
    "w2",
    "w3",
    "friction",
    "reward",
    "td_error",
    "value",
    "heading_deg",
    "target_deg",
    "s1_deg",
    "s3",
    "s4",
)
"""Columns of the worker's downsampled curve history (one row per control step, decimated)."""


def curve_row(rec: StepRecord) -> tuple[float, ...]:
    """The values of :data:`CURVE_COLUMNS` for one control step."""
    w = rec.weights
    s = rec.features
    return (
        rec.t_s,
        w[0],
        w[1],
        w[2],
        rec.friction,
        rec.reward,
        rec.td_error,
        rec.value,
        math.degrees(rec.heading_rad),
        rec.target_deg,
        math.degrees(s[0]),
        s[2],
        s[3],
    )


class Curves(_Frozen):
    """The live run's curves, downsampled to at most a few hundred points over the whole run."""

    run_id: str | None
    steps: int = Field(description="control steps done when the curves were taken (changes when they do)")
    columns: dict[str, list[float | None]] = Field(
        description="one list per column: "
        + ", ".join(CURVE_COLUMNS)
        + " (heading and s1 in degrees); null where a step has no value (td_error, value and the "
        "weights of a run driven by a policy that reports no learner)"
    )
    motoneurons_left: list[float] = Field(description="MN output of every CPG segment, head first")
    motoneurons_right: list[float]
    joint_torque_nm: list[float] = Field(
        default_factory=list,
        description="each joint's muscle torque now, head first (N m, eq. (1)'s sign: as the motor "
        "delivered it, its damping term included)",
    )
    torque_limit_low_nm: list[float] = Field(
        default_factory=list,
        description="the least torque each joint's motor can deliver at its speed now (N m, the "
        "torque's sign; docs/design-choices.md#motors-and-rolling-loss); empty for ideal motors",
    )
    torque_limit_high_nm: list[float] = Field(
        default_factory=list,
        description="the most torque each joint's motor can deliver at its speed now (N m); empty "
        "for ideal motors",
    )
    best_w3: list[float] = Field(
        default_factory=list,
        description="at each point, the best w3 in the drive band for that point's friction, from the "
        "shipped landscape table of the default config, interpolated in log friction (a display aid: "
        "the learner never reads it; docs/results.md#the-drives-regret)",
    )


# ---------------------------------------------------------------------- filling them
def status_of(
    trainer: Trainer | None,
    rec: StepRecord | None,
    *,
    state: RunState,
    pacer: Pacer,
    error: str | None,
    last_friction: FrictionChange | None,
    floor: list[FloorPatch] | None = None,
) -> Status:
    """The status of the worker's ``trainer`` after step record ``rec`` (or its last one), the worker
    being in ``state``. Runs in the worker thread, after every step: built without validation (the
    values are the worker's own, of the right types), a few microseconds. ``floor``: the run's
    patches as :class:`FloorView` keeps them (rebuilt only when they change)."""
    fields: dict[str, Any] = {
        "state": state,
        "speed": pacer.label,
        "speed_factor": pacer.speed,
        "error": error,
        "last_friction_change": last_friction,
    }
    if trainer is not None:
        plant = trainer.plant
        last = rec or plant.last
        fields.update(
            run_id=plant.run_id,
            sim_time_s=round(plant.sim_time_s, 6),
            duration_s=plant.cfg.duration_s,
            friction=plant.friction,
            target_heading_deg=plant.target_deg,
            failure=plant.failure,
            seed=plant.cfg.seed,
            floor_version=plant.floor.version,
        )
        if floor:
            fields["floor"] = floor

        w = last.weights if last is not None else trainer.weights
        fields["weights"] = Weights.model_construct(w1=float(w[0]), w2=float(w[1]), w3=float(w[2]))
        if last is not None:
            s = last.features
            fields["features"] = Features.model_construct(
                s1_deg=math.degrees(float(s[0])), s2_rad=float(s[1]), s3=float(s[2]), s4=float(s[3])
            )
            fields.update(
                head_friction=last.head_friction or last.friction,
                heading_deg=math.degrees(last.heading_rad),
                reward=float(last.reward),
                td_error=float(last.td_error),
            )
    return Status.model_construct(**fields)


def round_significant(values: np.ndarray, digits: int = 6) -> list[float]:
    """``values`` rounded to ``digits`` significant digits (short JSON), as a list."""
    values = np.asarray(values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        exponent = np.floor(np.log10(np.abs(values)))
    exponent = np.where(np.isfinite(exponent), exponent, 0.0)
    scale = 10.0 ** (digits - 1 - exponent)
    return (np.round(values * scale) / scale).tolist()


def curves_of(trainer: Trainer | None, steps: int, history: DownsampledHistory) -> Curves:
    """The curves of ``history`` (columns :data:`CURVE_COLUMNS`) and the motoneuron outputs now."""
    columns = dict(zip(CURVE_COLUMNS, history.columns(), strict=True))
    mn = trainer.plant.motoneurons() if trainer is not None else np.zeros((0, 2))
    torque: list[float] = []
    low: list[float] = []
    high: list[float] = []
    plant = "ideal"
    if trainer is not None:
        plant = table_plant(trainer.plant.cfg)
        system = trainer.plant.system
        delivered, lo, hi = system.joint_torques()
        torque = round_significant(delivered, 4)
        if system.cfg.motor.limited:
            low, high = round_significant(lo, 4), round_significant(hi, 4)
    return Curves.model_construct(
        run_id=trainer.plant.run_id if trainer is not None else None,
        steps=steps,
        columns={name: round_significant(values) for name, values in columns.items()},
        motoneurons_left=round_significant(mn[:, 0], 4),
        motoneurons_right=round_significant(mn[:, 1], 4),
        joint_torque_nm=torque,
        torque_limit_low_nm=low,
        torque_limit_high_nm=high,
        best_w3=round_significant(best_w3_at(columns["friction"], plant=plant), 4),
    )
