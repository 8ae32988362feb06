"""The REST API: control of the live run, its status and curves, the runs table and log downloads
(OpenAPI at /docs; every answer has a declared model).

Handlers never touch the Trainer: they validate, put a typed command on the worker's queue and wait
(without blocking the event loop) for the worker's answer, which comes between two control steps.
"""

from __future__ import annotations

import asyncio
import math
import time
from concurrent.futures import Future
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, ConfigDict, Field, StrictBool, create_model

from learning.config import MAX_FRICTION, ConfigError, ExperimentConfig, Friction, merge, patch_model
from learning.pose_log import PoseLogError
from learning.states import RunState
from server import experiments, runs
from server import runs as runs_mod
from server.commands import (
    MAX_SPEED_FACTOR,
    Command,
    CommandError,
    NewRun,
    Pause,
    Resume,
    SetFriction,
    SetSpeed,
)
from server.status import CURVE_COLUMNS, Curves, FrictionChange, Status, round_significant
from server.timeline import VIEW_KEY_RE, NoPoseLog, PoseAt, RunPoses, ViewState

REPLY_TIMEOUT_S = 30.0
"""How long a handler waits for the worker (starting a run takes about a second)."""

_bearer = HTTPBearer(auto_error=False, description="needed for every POST when the server has a token")


async def bearer_doc(credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """Declares the bearer token in the OpenAPI schema; GuardMiddleware enforces it."""


# ---------------------------------------------------------------------- models
StrictFinite = Annotated[float, Field(strict=True, allow_inf_nan=False)]


class FrictionRequest(BaseModel):
    """A new wheel-floor friction coefficient."""

    model_config = ConfigDict(extra="forbid")
    value: Friction


class FrictionReply(FrictionChange):
    """The change, once its control step has begun (or, while paused, queued: ``pending``)."""

    run_id: str
    pending: bool = False


class SpeedRequest(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False, extra="forbid")
    factor: Literal["max"] | Annotated[StrictFinite, Field(gt=0, le=MAX_SPEED_FACTOR)] = Field(
        description=f'sim seconds per wall second (0 < factor <= {MAX_SPEED_FACTOR:g}), or "max"'
    )


class SpeedReply(BaseModel):
    speed: str = Field(description='the pacing now: "x1", "x10", ..., or "max"')


NewRunRequest = create_model(
    "NewRunRequest",
    __base__=patch_model(ExperimentConfig),
    __doc__="Fields of the new run's ExperimentConfig (every one optional, nested tables partial); the "
    "rest come from the server's config. ``config`` may hold overrides too (nested tables), as before.",
    config=(
        dict[str, Any] | None,
        Field(None, description='more overrides as nested tables, e.g. {"learner": {"sigma": 0.06}}'),
    ),
)


class NewRunReply(BaseModel):
    run_id: str
    run_dir: str = Field(description="the run's folder on the server")
    status: Status


class Limits(BaseModel):
    """What the page needs to know to check input before sending it."""

    max_friction: float = Field(description="friction must be in (0, max_friction]")
    max_speed_factor: float


class Info(Limits):
    viser_port: int | None = Field(description="the 3D view's port (same host); null without it")
    token_required: bool = Field(description="whether state-changing requests need a bearer token")
    base_config: dict[str, Any] = Field(description="the config new runs start from")


class Health(BaseModel):
    ok: bool
    worker_alive: bool


class RunRow(BaseModel):
    """One run folder."""

    run_id: str
    started_utc: str | None
    seed: int | None
    duration_s: float | None
    state: RunState | None = Field(description='"interrupted": no summary.json and not the live run')
    sim_time_s: float | None
    failure: str | None
    files: list[str]
    current: bool = Field(description="whether this is the live run")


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
    run_id: str | None = Field(None, description="the run to show; null: back to the live run")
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


class ExperimentRow(BaseModel):
    """One experiment folder under ``<runs>/experiments/``."""

    experiment_id: str
    name: str | None
    description: str
    state: Literal["running", "finished", "interrupted"] = Field(
        description='"interrupted": not all runs done and no process of this server runs it'
    )
    n_runs: int
    done: int = Field(description="runs finished or failed")
    finished: int
    failed: int
    running: int
    created_utc: str | None
    updated_utc: str | None
    engine: str | None


class ExperimentDetail(ExperimentRow):
    runs: list[dict[str, Any]] = Field(
        description="every run: run_id, id (for /api/compare), params, cell, state"
    )
    report: dict[str, Any] = Field(description="as snakecpg experiment report --json")
    file: str = Field(description="the experiment file it ran")


class ExperimentStart(BaseModel):
    """Start a shipped experiment (``snakecpg experiment list``) beside the live run."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(description="a shipped experiment's name")
    seeds: Annotated[int, Field(strict=True, ge=1, le=1000)] | None = Field(
        None, description="run seeds 0..seeds-1 instead of the file's"
    )
    jobs: Annotated[int, Field(strict=True, ge=1, le=64)] = Field(1, description="runs at once (processes)")


class ExperimentStarted(BaseModel):
    experiment_id: str
    name: str
    n_runs: int
    jobs: int


class CompareRun(BaseModel):
    id: str
    experiment_id: str | None
    cell: str | None
    rows: int = Field(description="rows of the run's metrics.csv (before downsampling)")
    columns: dict[str, list[float | None]] = Field(description="on the reply's t_s; null past the run's end")


class CompareGroup(BaseModel):
    """Runs of one experiment's grid cell: the mean and its 95 % band (mean +- 1.96 standard errors)."""

    experiment_id: str
    cell: str
    runs: list[str]
    columns: dict[str, dict[str, list[float | None]]] = Field(description="column -> {mean, lo, hi} on t_s")


class CompareReply(BaseModel):
    columns: list[str]
    points: int
    t_s: list[float] = Field(description="the common time grid (s) of every curve")
    runs: list[CompareRun]
    groups: list[CompareGroup]


# ---------------------------------------------------------------------- helpers
def _worker(request: Request):
    worker = request.app.state.worker
    if worker is None or not worker.is_alive():
        raise HTTPException(503, "the training worker is not running")
    return worker


def _status(request: Request) -> Status:
    worker = request.app.state.worker
    if worker is None:
        raise HTTPException(503, "the training worker is not running")
    return worker.status().model_copy(update={"viewers": request.app.state.viewer_count()})


def _current(request: Request) -> Status | None:
    worker = request.app.state.worker
    return worker.status() if worker is not None else None


async def _ask(request: Request, command: Command) -> dict[str, Any]:
    future: Future = _worker(request).submit(command)
    try:
        return await asyncio.wait_for(asyncio.wrap_future(future), REPLY_TIMEOUT_S)
    except CommandError as exc:
        raise HTTPException(409, str(exc)) from None
    except TimeoutError:
        raise HTTPException(503, "the training worker did not answer in time") from None


def config_error_detail(exc: ConfigError) -> list[dict[str, Any]]:
    """A ConfigError as a FastAPI-style 422 detail: one entry per problem, ``loc`` the field's path."""
    out = []
    for path, message in exc.errors:
        loc = ["body", *path.replace("[", ".").replace("]", "").split(".")] if path else ["body"]
        out.append({"loc": loc, "msg": f"{path}: {message}" if path else message, "type": "config_error"})
    return out


def _poses(request: Request, run_id: str) -> RunPoses:
    path = _find(request, run_id)
    try:
        return request.app.state.poses.get(path)
    except NoPoseLog as exc:
        raise HTTPException(409, str(exc)) from None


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
        raise HTTPException(
            422,
            [
                {
                    "loc": field,
                    "msg": f"t_s must be within the run's logged range [{lo:g}, {hi:g}] s, got {t_s:g}",
                    "type": "out_of_range",
                    "range": [lo, hi],
                }
            ],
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


def _view_key(key: str) -> str:
    if not VIEW_KEY_RE.fullmatch(key):
        raise HTTPException(
            422,
            [{"loc": ["path", "key"], "msg": "a view key is 16-64 lower-case hex digits", "type": "value"}],
        )
    return key


def _view_reply(request: Request, state: ViewState) -> ViewReply:
    registry = request.app.state.views
    base = {
        "key": state.key,
        "connected": registry.connected(state.key),
        "playing": state.playing,
        "rate": state.rate,
    }
    if state.live or state.run_dir is None:
        return ViewReply(**base, live=True, run_id=None, t_s=None, t_start_s=None, t_end_s=None, pose=None)
    try:
        poses = request.app.state.poses.get(state.run_dir)
    except NoPoseLog as exc:
        raise HTTPException(409, str(exc)) from None
    t_range = _reading(poses.time_range)
    t = state.time_at(time.perf_counter(), t_range)
    at = _reading(poses.pose_at, t)
    return ViewReply(
        **base,
        live=False,
        run_id=state.run_id,
        t_s=round(t, 6),
        t_start_s=t_range[0] if t_range else None,
        t_end_s=t_range[1] if t_range else None,
        pose=_pose_reply(at) if at is not None else None,
    )


# ---------------------------------------------------------------------- routers
status_router = APIRouter(prefix="/api", tags=["status"])
control_router = APIRouter(prefix="/api", tags=["control"], dependencies=[Depends(bearer_doc)])
runs_router = APIRouter(prefix="/api/runs", tags=["runs"])
VIEWS_PREFIX = "/api/views/"
"""Setting a browser's own view changes nothing shared: no token needed (GuardMiddleware)."""
views_router = APIRouter(prefix="/api/views", tags=["timeline"])
experiments_router = APIRouter(prefix="/api/experiments", tags=["experiments"])
compare_router = APIRouter(prefix="/api", tags=["experiments"])


@status_router.get("/health")
async def health(request: Request) -> Health:
    """Liveness: the server answers and whether its training worker is alive."""
    worker = request.app.state.worker
    return Health(ok=True, worker_alive=bool(worker is not None and worker.is_alive()))


@status_router.get("/info")
async def info(request: Request) -> Info:
    """What the dashboard page needs to know: the viser port, whether a token is needed, limits."""
    state = request.app.state
    return Info(
        viser_port=state.viser_port,
        token_required=state.settings.token is not None,
        max_friction=MAX_FRICTION,
        max_speed_factor=MAX_SPEED_FACTOR,
        base_config=state.base_config_dict,
    )


@status_router.get("/status")
async def status(request: Request) -> Status:
    """The live run: id, state, sim time, real-time factor (over the last 2 s), friction, target,
    weights, features, speed, failure, error, the last friction change and the viewers."""
    return _status(request)


@status_router.get("/curves")
async def curves(request: Request) -> Curves:
    """The live run's curves over the whole run, downsampled (at most ~800 points), and the
    motoneuron output along the body; taken about twice a second."""
    worker = request.app.state.worker
    if worker is None:
        raise HTTPException(503, "the training worker is not running")
    return worker.curves()


@control_router.post("/friction")
async def set_friction(body: FrictionRequest, request: Request) -> FrictionReply:
    """Change the friction from the next control step on. The answer comes once that step has begun
    (so the change has reached the physics) and gives the sim time it applies at; it shows in the
    status and in events.jsonl. While paused, it applies when the run resumes."""
    return FrictionReply(**await _ask(request, SetFriction(body.value, source="api")))


@control_router.post("/pause")
async def pause(request: Request) -> Status:
    """Stop stepping; the run stays open (409 if no run is in progress)."""
    await _ask(request, Pause())
    return _status(request)


@control_router.post("/resume")
async def resume(request: Request) -> Status:
    """Continue a paused run."""
    await _ask(request, Resume())
    return _status(request)


@control_router.post("/speed")
async def set_speed(body: SpeedRequest, request: Request) -> SpeedReply:
    """Pace sim time at ``factor`` x wall time (1 = real time), or "max" (as fast as possible)."""
    factor = None if body.factor == "max" else float(body.factor)
    return SpeedReply(**await _ask(request, SetSpeed(factor)))


@runs_router.post("", dependencies=[Depends(bearer_doc)], status_code=201)
async def new_run(body: NewRunRequest, request: Request) -> NewRunReply:  # type: ignore[valid-type]
    """End the current run cleanly (its summary.json is written) and start a new one. Fields not
    given come from the server's config (the paper's by default). Bad fields: 422 naming them."""
    overrides = merge(body.config or {}, body.model_dump(exclude_unset=True, exclude={"config"}))
    try:
        config = request.app.state.make_config(overrides)
    except ConfigError as exc:
        raise HTTPException(422, config_error_detail(exc)) from None
    reply = await _ask(request, NewRun(config))
    return NewRunReply(**reply, status=_status(request))


@runs_router.get("")
async def list_runs(request: Request) -> list[RunRow]:
    """Every run folder, newest first: id, start time, state ("interrupted" for a folder without
    summary.json that is not the live run), sim time so far, seed, duration, files."""
    rows = await run_in_threadpool(runs.list_runs, request.app.state.settings.runs_dir, _current(request))
    return [RunRow(**row) for row in rows]


def _find(request: Request, run_id: str):
    try:
        return runs.run_dir(request.app.state.settings.runs_dir, run_id)
    except runs.RunNotFound as exc:
        raise HTTPException(404, str(exc)) from None


def _is_live(request: Request, run_id: str) -> bool:
    st = _current(request)
    return st is not None and st.run_id == run_id and st.state.is_live


@runs_router.get("/{run_id}")
async def get_run(run_id: str, request: Request) -> RunRow:
    """One row of the runs table."""
    return RunRow(**runs.describe_run(_find(request, run_id), _current(request)))


@runs_router.get("/{run_id}/pose", tags=["timeline"])
async def run_pose(
    run_id: str,
    request: Request,
    t_s: Annotated[float, Query(allow_inf_nan=False, description="sim time (s) in the run's logged range")],
) -> PoseReply:
    """The links' and wheels' positions and orientations at the logged step nearest ``t_s``, and that
    step's time (from the run's pose log; 422 with the run's range if ``t_s`` is outside it, 409 for a
    run without a pose log)."""
    poses = _poses(request, run_id)
    _check_time(t_s, _range_or_409(poses), ["query", "t_s"])
    at = await run_in_threadpool(_reading, poses.pose_at, t_s)
    if at is None:  # pragma: no cover - the range check saw a logged step
        raise HTTPException(409, f"run {run_id} has no logged step yet")
    return _pose_reply(at)


@runs_router.get("/{run_id}/timeline", tags=["timeline"])
async def run_timeline(run_id: str, request: Request) -> TimelineReply:
    """The run's logged time range and its friction and target changes (the timeline's marks)."""
    poses = _poses(request, run_id)
    t_range = _reading(poses.time_range)
    return TimelineReply(
        run_id=run_id,
        t_start_s=t_range[0] if t_range else None,
        t_end_s=t_range[1] if t_range else None,
        steps=_reading(poses.steps),
        live=_is_live(request, run_id),
        initial_friction=poses.cfg.friction_schedule[0][1],
        initial_target_deg=poses.cfg.target_heading_deg,
        changes=[Change(t_s=c.t_s, kind=c.kind, value=c.value) for c in poses.changes()],
    )


@runs_router.get("/{run_id}/curves", tags=["timeline"])
async def run_curves(
    run_id: str,
    request: Request,
    points: Annotated[int, Query(ge=2, le=5000, description="at most this many points per column")] = 800,
) -> Curves:
    """Any run's curves (the columns of ``GET /api/curves``) from its metrics.csv, downsampled on the
    server to at most ``points`` points; the motoneuron lists are empty (see the pose endpoint)."""
    path = _find(request, run_id)
    columns = await run_in_threadpool(runs.curve_columns, path, points)
    return Curves.model_construct(
        run_id=run_id,
        steps=columns.pop("_rows"),
        columns={name: round_significant(columns[name]) for name in CURVE_COLUMNS},
        motoneurons_left=[],
        motoneurons_right=[],
    )


@runs_router.get(
    "/{run_id}/{filename}",
    responses={200: {"description": "the file (a live run's logs up to their last complete line)"}},
)
async def download(run_id: str, filename: str, request: Request) -> Response:
    """Download metrics.csv, events.jsonl, config.json, summary.json, or bundle.zip (all files)."""
    path = _find(request, run_id)
    live = _is_live(request, run_id)
    disposition = {"Content-Disposition": f'attachment; filename="{run_id}-{filename}"'}
    if filename == "bundle.zip":
        data = await run_in_threadpool(runs.bundle, path, live)
        return Response(data, media_type="application/zip", headers=disposition)
    if filename not in runs.LOG_FILES:
        raise HTTPException(404, f"no file {filename!r}; choose from {', '.join(runs.LOG_FILES)}, bundle.zip")
    file = path / filename
    if not file.is_file():
        raise HTTPException(404, f"{filename} does not exist (yet) for run {run_id}")
    media = runs.MEDIA_TYPES[filename]
    if live and filename in ("metrics.csv", "events.jsonl"):
        data = await run_in_threadpool(runs.read_complete, file)
        return Response(data, media_type=media, headers=disposition)
    return FileResponse(file, media_type=media, headers=disposition)


@views_router.get("/{key}")
async def get_view(key: str, request: Request) -> ViewReply:
    """What the browser view with this key shows now (its time advances while it plays)."""
    return _view_reply(request, request.app.state.views.get(_view_key(key)))


@views_router.put("/{key}")
async def set_view(key: str, body: ViewRequest, request: Request) -> ViewReply:
    """Set what one browser's 3D view shows: run ``run_id`` at ``t_s`` (held, or playing at x1 or
    x10), or the live run again (``run_id`` null). Only the viser view that connected with this key
    changes (``ws://host:port/view/<key>``); every other browser keeps its own view. This changes
    nothing shared, so it needs no token (like a read). 422 for ``t_s`` outside the run's logged range
    (with the range), 409 for a run without a pose log."""
    key = _view_key(key)
    registry = request.app.state.views
    now = time.perf_counter()
    if body.run_id is None:
        state = registry.set(ViewState(key=key, playing=False, rate=float(body.rate)))
        return _view_reply(request, state)
    poses = _poses(request, body.run_id)
    t_range = _range_or_409(poses)
    previous = registry.get(key)
    if body.t_s is not None:
        _check_time(body.t_s, t_range, ["body", "t_s"])
        t = body.t_s
    elif previous.run_dir == poses.run_dir:
        t = previous.time_at(now, t_range)
    else:
        t = t_range[0]
    state = ViewState(
        key=key,
        run_id=poses.run_id,
        run_dir=poses.run_dir,
        t_anchor_s=t,
        wall_anchor_s=now,
        playing=body.playing,
        rate=float(body.rate),
    )
    return _view_reply(request, registry.set(state))


def _experiment(request: Request, experiment_id: str):
    try:
        return experiments.experiment_dir(request.app.state.settings.runs_dir, experiment_id)
    except experiments.ExperimentNotFound as exc:
        raise HTTPException(404, str(exc)) from None


@experiments_router.get("")
async def list_experiments(request: Request) -> list[ExperimentRow]:
    """The experiment folders under ``<runs>/experiments/``, newest first, with their progress."""
    state = request.app.state
    rows = await run_in_threadpool(
        experiments.list_experiments, state.settings.runs_dir, state.experiment_procs
    )
    return [ExperimentRow(**row) for row in rows]


class ShippedExperiment(BaseModel):
    name: str
    n_runs: int
    description: str


@experiments_router.get("/shipped")
async def shipped_experiments() -> list[ShippedExperiment]:
    """The experiments that can be started here (``snakecpg experiment list``)."""
    from learning.study import load_study, shipped

    out = []
    for name, path in shipped().items():
        study = load_study(path)
        out.append(ShippedExperiment(name=name, n_runs=len(study.runs()), description=study.description))
    return out


@experiments_router.get("/{experiment_id}")
async def get_experiment(experiment_id: str, request: Request) -> ExperimentDetail:
    """One experiment: its progress, every run with its state, and its report (successes with 95 %
    Wilson intervals per grid cell, per-phase means with 95 % bootstrap intervals, final weights)."""
    path = _experiment(request, experiment_id)
    detail = await run_in_threadpool(experiments.experiment_detail, path, request.app.state.experiment_procs)
    return ExperimentDetail(**detail)


@experiments_router.post("", dependencies=[Depends(bearer_doc)], status_code=201)
async def start_experiment(body: ExperimentStart, request: Request) -> ExperimentStarted:
    """Start a shipped experiment in a process of its own, beside the live run (``seeds``: 0..seeds-1
    instead of the file's; ``jobs`` runs at once). 422 for an unknown name."""
    state = request.app.state
    try:
        started = await run_in_threadpool(
            experiments.start_experiment,
            state.settings.runs_dir,
            state.experiment_procs,
            body.name,
            body.seeds,
            body.jobs,
        )
    except ConfigError as exc:
        raise HTTPException(422, config_error_detail(exc)) from None
    return ExperimentStarted(**started)


@compare_router.get("/compare")
async def compare_runs(
    request: Request,
    runs: Annotated[str, Query(description="run ids, comma-separated: RUN_ID or EXPERIMENT_ID/RUN_ID")],
    columns: Annotated[
        str, Query(description="comma-separated: " + ", ".join(experiments.COMPARE_COLUMNS))
    ] = ("w1,w2,w3"),
    points: Annotated[int, Query(ge=2, le=2000, description="at most this many points per run")] = 300,
) -> CompareReply:
    """Any runs' curves against sim time, downsampled on the server (a 3000 s run's 30000 rows never
    go to the browser), and the mean and 95 % band of the runs that share an experiment's grid cell."""
    refs = [r for r in (s.strip() for s in runs.split(",")) if r]
    if not refs or len(refs) > experiments.MAX_COMPARE_RUNS:
        raise HTTPException(
            422,
            [
                {
                    "loc": ["query", "runs"],
                    "msg": f"give 1 to {experiments.MAX_COMPARE_RUNS} run ids",
                    "type": "value",
                }
            ],
        )
    cols = [c for c in (s.strip() for s in columns.split(",")) if c]
    bad = [c for c in cols if c not in experiments.COMPARE_COLUMNS]
    if not cols or bad:
        raise HTTPException(
            422,
            [
                {
                    "loc": ["query", "columns"],
                    "msg": f"unknown column(s) {', '.join(bad) or '(none given)'}; choose from "
                    + ", ".join(experiments.COMPARE_COLUMNS),
                    "type": "value",
                }
            ],
        )
    for ref in refs:
        try:
            experiments.resolve_run(request.app.state.settings.runs_dir, ref)
        except (runs_mod.RunNotFound, experiments.ExperimentNotFound) as exc:
            raise HTTPException(404, f"{ref}: {exc}") from None
    doc = await run_in_threadpool(
        experiments.compare, request.app.state.settings.runs_dir, refs, cols, points
    )
    return CompareReply(**doc)


def finite_or_str(value: Any) -> Any:
    """JSON-safe copy of a validation error's fields (NaN/inf inputs become strings)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: finite_or_str(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_str(v) for v in value]
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)
