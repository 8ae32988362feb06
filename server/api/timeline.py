"""Time travel: any run's pose at a time, its timeline and curves, and each browser's own view.

``GET /api/runs/{run_id}/pose|timeline|curves`` read a run's folder (the live one too);
``GET/PUT /api/views/{key}`` get and set what one browser's 3D view shows. Setting a browser's own
view changes nothing shared, so it needs no token (like a read).
"""

from __future__ import annotations

import time
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Query
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from snakecpg.learning.record.pose_log import PoseLogError
from snakecpg.learning.studies.tables import best_w3_at
from snakecpg.server.api.deps import (
    RUN_ID_PATTERN,
    RunId,
    ServerState,
    State,
    StrictFinite,
    ViewKey,
    find_run,
    is_live,
    run_poses,
)
from snakecpg.server.api.errors import WRITE_ANSWERS, answers, unprocessable
from snakecpg.server.live.status import CURVE_COLUMNS, Curves, round_significant
from snakecpg.server.store import runs
from snakecpg.server.store.poses import NoPoseLog, PoseAt, RunPoses
from snakecpg.server.viewer.views import ViewState

router = APIRouter(prefix="/api/runs", tags=["runs"])
"""A run's timeline: its routes are tagged both runs and timeline."""
VIEWS_PREFIX = "/api/views/"
views_router = APIRouter(prefix="/api/views", tags=["timeline"])


class Placement(BaseModel):
    """Where bodies are: one position (m) and one orientation (quaternion w, x, y, z) per body."""

    positions: list[list[float]]
    wxyzs: list[list[float]]


class PoseReply(BaseModel):
    """The snake at one logged step of a run."""

    run_id: str
    t_s: float = Field(description="sim time of the logged step shown (s), the one nearest the time asked")
    step: int | None = Field(description="the step's index in the pose log (0: the first); null between")
    head_xy: list[float] = Field(description="x, y of the head link's front joint (m), as head_x_m, head_y_m")
    links: Placement = Field(description="the links, head first (each body at its front joint)")
    wheels: Placement = Field(description="the wheels, left then right per link, head first")
    motoneurons_left: list[float] = Field(description="MN outputs then (the latest motoneurons.bin record)")
    motoneurons_right: list[float]
    friction: float
    target_deg: float


class Change(BaseModel):
    t_s: float = Field(description="sim time of the change (s); it applies to the steps after it")
    kind: Literal["friction", "target"]
    value: float


class TimelineReply(BaseModel):
    """What a run's timeline spans, and its marks."""

    run_id: str
    t_start_s: float | None = Field(description="first logged step (s); null while nothing is logged")
    t_end_s: float | None = Field(description="last logged step (s); grows while the run is live")
    steps: int
    live: bool
    initial_friction: float
    initial_target_deg: float
    changes: list[Change]


class ViewRequest(BaseModel):
    """What one browser's 3D view shows: the live run (``run_id`` null) or run ``run_id`` at ``t_s``."""

    model_config = ConfigDict(extra="forbid")
    run_id: Annotated[str, Field(pattern=RUN_ID_PATTERN, max_length=64)] | None = Field(
        None, description="the run to show; null: back to the live run"
    )
    t_s: StrictFinite | None = Field(
        None, description="sim time to show (s); null: the time on show now (or the run's start)"
    )
    playing: StrictBool = Field(False, description="play from t_s on at ``rate``; false: hold t_s")
    rate: Literal[1, 10] = Field(1, description="sim seconds per wall second while playing (x1 or x10)")


class ViewReply(BaseModel):
    """What one browser's 3D view shows now."""

    key: str
    live: bool
    run_id: str | None
    connected: bool = Field(description="whether a viser view with this key is connected")
    playing: bool
    rate: float
    t_s: float | None = Field(description="the time on show (s); null when live")
    t_start_s: float | None
    t_end_s: float | None
    pose: PoseReply | None = Field(description="the logged step nearest t_s; null when live")


# ---------------------------------------------------------------------- helpers
def _reading(fn, *args):
    """``fn(*args)`` on a run's pose log; 409 if the log cannot be read (deleted under the server)."""
    try:
        return fn(*args)
    except PoseLogError as exc:
        raise HTTPException(409, f"the pose log cannot be read: {exc}") from None


def _range_or_409(poses: RunPoses) -> tuple[float, float]:
    t_range = _reading(poses.time_range)
    if t_range is None:
        raise HTTPException(409, f"run {poses.run_id} has no logged step yet")
    return t_range


def _check_time(t_s: float, t_range: tuple[float, float], field: list[str]) -> None:
    lo, hi = t_range
    if not (lo - 1e-6 <= t_s <= hi + 1e-6):
        raise unprocessable(
            field,
            f"t_s must be within the run's logged range [{lo:g}, {hi:g}] s, got {t_s:g}",
            "out_of_range",
            range=[lo, hi],
        )


def _pose_reply(at: PoseAt) -> PoseReply:
    n = at.n_links
    pos = np.round(at.pose.positions, 6)
    q = np.round(at.pose.wxyzs, 6)
    mn = at.pose.motoneurons
    return PoseReply(
        run_id=at.run_id,
        t_s=round(at.t_s, 6),
        step=at.step,
        head_xy=[float(pos[0, 0]), float(pos[0, 1])],
        links=Placement(positions=pos[:n].tolist(), wxyzs=q[:n].tolist()),
        wheels=Placement(positions=pos[n:].tolist(), wxyzs=q[n:].tolist()),
        motoneurons_left=round_significant(mn[:, 0], 3),
        motoneurons_right=round_significant(mn[:, 1], 3),
        friction=at.friction,
        target_deg=at.target_deg,
    )


def _view_reply(state: ServerState, view: ViewState) -> ViewReply:
    base = {
        "key": view.key,
        "connected": state.views.connected(view.key),
        "playing": view.playing,
        "rate": view.rate,
    }
    if view.live or view.run_dir is None:
        return ViewReply(**base, live=True, run_id=None, t_s=None, t_start_s=None, t_end_s=None, pose=None)
    try:
        poses = state.poses.get(view.run_dir)
    except NoPoseLog as exc:
        raise HTTPException(409, str(exc)) from None
    t_range = _reading(poses.time_range)
    t = view.time_at(time.perf_counter(), t_range)
    at = _reading(poses.pose_at, t)
    return ViewReply(
        **base,
        live=False,
        run_id=view.run_id,
        t_s=round(t, 6),
        t_start_s=t_range[0] if t_range else None,
        t_end_s=t_range[1] if t_range else None,
        pose=_pose_reply(at) if at is not None else None,
    )


# ---------------------------------------------------------------------- a run's timeline
@router.get("/{run_id}/pose", tags=["timeline"], responses=answers(404, 409, 422))
async def run_pose(
    run_id: RunId,
    state: State,
    t_s: Annotated[float, Query(allow_inf_nan=False, description="sim time (s) in the run's logged range")],
) -> PoseReply:
    """The links' and wheels' positions and orientations at the logged step nearest ``t_s``, and that
    step's time (from the run's pose log; 422 with the run's range if ``t_s`` is outside it, 409 for a
    run without a pose log)."""
    poses = run_poses(state, run_id)
    _check_time(t_s, _range_or_409(poses), ["query", "t_s"])
    at = await run_in_threadpool(_reading, poses.pose_at, t_s)
    if at is None:  # pragma: no cover - the range check saw a logged step
        raise HTTPException(409, f"run {run_id} has no logged step yet")
    return _pose_reply(at)


@router.get("/{run_id}/timeline", tags=["timeline"], responses=answers(404, 409, 422))
async def run_timeline(run_id: RunId, state: State) -> TimelineReply:
    """The run's logged time range and its friction and target changes (the timeline's marks)."""
    poses = run_poses(state, run_id)
    t_range = _reading(poses.time_range)
    return TimelineReply(
        run_id=run_id,
        t_start_s=t_range[0] if t_range else None,
        t_end_s=t_range[1] if t_range else None,
        steps=_reading(poses.steps),
        live=is_live(state, run_id),
        initial_friction=poses.cfg.friction_schedule[0][1],
        initial_target_deg=poses.cfg.target_heading_deg,
        changes=[Change(t_s=c.t_s, kind=c.kind, value=c.value) for c in poses.changes()],
    )


@router.get("/{run_id}/curves", tags=["timeline"], responses=answers(404, 409, 422))
async def run_curves(
    run_id: RunId,
    state: State,
    points: Annotated[int, Query(ge=2, le=5000, description="at most this many points per column")] = 800,
) -> Curves:
    """Any run's curves (the columns of ``GET /api/curves``) from its metrics.csv, downsampled on the
    server to at most ``points`` points; the motoneuron lists are empty (see the pose endpoint)."""
    path = find_run(state, run_id)
    columns = await run_in_threadpool(runs.curve_columns, path, points)
    plant = await run_in_threadpool(runs.run_plant, path)
    return Curves.model_construct(
        run_id=run_id,
        steps=columns.pop("_rows"),
        columns={name: round_significant(columns[name]) for name in CURVE_COLUMNS},
        motoneurons_left=[],
        motoneurons_right=[],
        best_w3=round_significant(best_w3_at(columns["friction"], plant=plant), 4),
    )


# ---------------------------------------------------------------------- each browser's view
@views_router.get("/{key}", responses=answers(409, 422))
async def get_view(key: ViewKey, state: State) -> ViewReply:
    """What the browser view with this key shows now (its time advances while it plays)."""
    return _view_reply(state, state.views.get(key))


@views_router.put("/{key}", responses={**answers(404, 409, 422), **WRITE_ANSWERS})
async def set_view(key: ViewKey, body: ViewRequest, state: State) -> ViewReply:
    """Set what one browser's 3D view shows: run ``run_id`` at ``t_s`` (held, or playing at x1 or
    x10), or the live run again (``run_id`` null). Only the viser view that connected with this key
    changes (``ws://host:port/view/<key>``); every other browser keeps its own view. This changes
    nothing shared, so it needs no token (like a read). 422 for ``t_s`` outside the run's logged range
    (with the range), 409 for a run without a pose log."""
    registry = state.views
    now = time.perf_counter()
    if body.run_id is None:
        view = registry.set(ViewState(key=key, playing=False, rate=float(body.rate)))
        return _view_reply(state, view)
    poses = run_poses(state, body.run_id)
    t_range = _range_or_409(poses)
    previous = registry.get(key)
    if body.t_s is not None:
        _check_time(body.t_s, t_range, ["body", "t_s"])
        t = body.t_s
    elif previous.run_dir == poses.run_dir:
        t = previous.time_at(now, t_range)
    else:
        t = t_range[0]
    view = ViewState(
        key=key,
        run_id=poses.run_id,
        run_dir=poses.run_dir,
        t_anchor_s=t,
        wall_anchor_s=now,
        playing=body.playing,
        rate=float(body.rate),
    )
    return _view_reply(state, registry.set(view))
