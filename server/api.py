"""The REST API: control of the live run, the runs table and log downloads (OpenAPI at /docs).

Handlers never touch the Trainer: they validate, put a typed command on the worker's queue and wait
(without blocking the event loop) for the worker's answer, which comes between two control steps.
"""

from __future__ import annotations

import asyncio
import math
from concurrent.futures import Future
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, ConfigDict, Field

from learning.config import MAX_FRICTION, ConfigError, parse_schedule
from server import runs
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

REPLY_TIMEOUT_S = 30.0
"""How long a handler waits for the worker (starting a run takes about a second)."""

_bearer = HTTPBearer(auto_error=False, description="needed for every POST when the server has a token")


async def bearer_doc(credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """Declares the bearer token in the OpenAPI schema; GuardMiddleware enforces it."""


# ---------------------------------------------------------------------- models
StrictFinite = Annotated[float, Field(strict=True, allow_inf_nan=False)]


class FrictionRequest(BaseModel):
    """A new wheel-floor friction coefficient."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")
    value: float = Field(
        gt=0, le=MAX_FRICTION, description=f"Coulomb friction coefficient, 0 < value <= {MAX_FRICTION:g}"
    )


class FrictionReply(BaseModel):
    value: float
    applies_at_s: float = Field(description="sim time (s) of the control step the change applies at")
    applied: bool = Field(description="true once that step has begun; false while the run is paused")
    run_id: str
    latency_ms: float | None = Field(None, description="wall time from the request to the physics change")
    applied_monotonic_s: float | None = Field(
        None,
        description="the server's time.perf_counter() (CLOCK_MONOTONIC on Linux) when the change reached "
        "the physics: lets a client on the same machine measure the latency from its own send time",
    )
    pending: bool = False


class SpeedRequest(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False, extra="forbid")
    factor: Literal["max"] | Annotated[StrictFinite, Field(gt=0, le=MAX_SPEED_FACTOR)] = Field(
        description=f'sim seconds per wall second (0 < factor <= {MAX_SPEED_FACTOR:g}), or "max"'
    )


class NewRunRequest(BaseModel):
    """Fields of the new run's ExperimentConfig; anything else goes in ``config`` (nested tables)."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid")
    seed: Annotated[int, Field(strict=True, ge=0, le=2**32 - 1)] | None = None
    duration_s: Annotated[StrictFinite, Field(gt=0, le=100_000)] | None = None
    friction_schedule: (
        list[Annotated[list[StrictFinite], Field(min_length=2, max_length=2)]]
        | Annotated[str, Field(strict=True, max_length=2000)]
        | None
    ) = Field(None, description='[[time_s, friction], ...] or "0:1.0,1000:0.1"')
    target_heading_deg: StrictFinite | None = None
    initial_heading_deg: StrictFinite | None = None
    config: dict[str, Any] | None = Field(
        None, description='any other ExperimentConfig fields, e.g. {"learner": {"sigma": 0.06}}'
    )


# ---------------------------------------------------------------------- helpers
def _worker(request: Request):
    worker = request.app.state.worker
    if worker is None or not worker.is_alive():
        raise HTTPException(503, "the training worker is not running")
    return worker


async def _ask(request: Request, command: Command) -> dict[str, Any]:
    future: Future = _worker(request).submit(command)
    try:
        return await asyncio.wait_for(asyncio.wrap_future(future), REPLY_TIMEOUT_S)
    except CommandError as exc:
        raise HTTPException(409, str(exc)) from None
    except TimeoutError:
        raise HTTPException(503, "the training worker did not answer in time") from None


def config_error_detail(exc: ConfigError) -> list[dict[str, Any]]:
    """A ConfigError ("learner.sigma: must be positive") as a FastAPI-style 422 detail."""
    msg = str(exc)
    field, sep, _ = msg.partition(":")
    loc = (
        ["body", *field.replace("[", ".").replace("]", "").split(".")]
        if sep and " " not in field
        else ["body"]
    )
    return [{"loc": loc, "msg": msg, "type": "config_error"}]


# ---------------------------------------------------------------------- routers
status_router = APIRouter(prefix="/api", tags=["status"])
control_router = APIRouter(prefix="/api", tags=["control"], dependencies=[Depends(bearer_doc)])
runs_router = APIRouter(prefix="/api/runs", tags=["runs"])


@status_router.get("/health")
async def health(request: Request) -> dict[str, Any]:
    """Liveness: the server answers and whether its training worker is alive."""
    worker = request.app.state.worker
    return {"ok": True, "worker_alive": bool(worker is not None and worker.is_alive())}


@status_router.get("/info")
async def info(request: Request) -> dict[str, Any]:
    """What the dashboard page needs to know: the viser port, whether a token is needed, limits."""
    state = request.app.state
    return {
        "viser_port": state.viser_port,
        "token_required": state.settings.token is not None,
        "max_friction": MAX_FRICTION,
        "max_speed_factor": MAX_SPEED_FACTOR,
        "base_config": state.base_config_dict,
    }


@status_router.get("/status")
async def status(request: Request) -> dict[str, Any]:
    """The live run: run_id, state (starting|running|paused|finished|failed|idle), sim_time_s,
    real_time_factor (over the last 2 s), friction, weights {w1, w2, w3}, speed, failure, error."""
    worker = request.app.state.worker
    if worker is None:
        raise HTTPException(503, "the training worker is not running")
    out = worker.status()
    out["viewers"] = request.app.state.viewer_count()
    return out


@control_router.post("/friction", response_model=FrictionReply)
async def set_friction(body: FrictionRequest, request: Request) -> dict[str, Any]:
    """Change the friction from the next control step on. The answer comes once that step has begun
    (so the change has reached the physics) and gives the sim time it applies at; it shows in the
    status and in events.jsonl. While paused, it applies when the run resumes."""
    return await _ask(request, SetFriction(body.value, source="api"))


@control_router.post("/pause")
async def pause(request: Request) -> dict[str, Any]:
    """Stop stepping; the run stays open (409 if no run is in progress)."""
    await _ask(request, Pause())
    return _worker(request).status()


@control_router.post("/resume")
async def resume(request: Request) -> dict[str, Any]:
    """Continue a paused run."""
    await _ask(request, Resume())
    return _worker(request).status()


@control_router.post("/speed")
async def set_speed(body: SpeedRequest, request: Request) -> dict[str, Any]:
    """Pace sim time at ``factor`` x wall time (1 = real time), or "max" (as fast as possible)."""
    factor = None if body.factor == "max" else float(body.factor)
    return await _ask(request, SetSpeed(factor))


@runs_router.post("", dependencies=[Depends(bearer_doc)], status_code=201)
async def new_run(body: NewRunRequest, request: Request) -> dict[str, Any]:
    """End the current run cleanly (its summary.json is written) and start a new one. Fields not
    given come from the server's config (the paper's by default)."""
    overrides: dict[str, Any] = dict(body.config or {})
    for name in ("seed", "duration_s", "target_heading_deg", "initial_heading_deg"):
        value = getattr(body, name)
        if value is not None:
            overrides[name] = value
    try:
        if isinstance(body.friction_schedule, str):
            overrides["friction_schedule"] = [list(e) for e in parse_schedule(body.friction_schedule)]
        elif body.friction_schedule is not None:
            overrides["friction_schedule"] = body.friction_schedule
        config = request.app.state.make_config(overrides)
    except ConfigError as exc:
        raise HTTPException(422, config_error_detail(exc)) from None
    reply = await _ask(request, NewRun(config))
    return {**reply, "status": _worker(request).status()}


@runs_router.get("")
async def list_runs(request: Request) -> list[dict[str, Any]]:
    """Every run folder, newest first: id, start time, state ("interrupted" for a folder without
    summary.json that is not the live run), sim time so far, seed, duration, files."""
    worker = request.app.state.worker
    current = worker.status() if worker is not None else None
    return await run_in_threadpool(runs.list_runs, request.app.state.settings.runs_dir, current)


def _find(request: Request, run_id: str):
    try:
        return runs.run_dir(request.app.state.settings.runs_dir, run_id)
    except runs.RunNotFound as exc:
        raise HTTPException(404, str(exc)) from None


def _is_live(request: Request, run_id: str) -> bool:
    worker = request.app.state.worker
    if worker is None:
        return False
    st = worker.status()
    return st.get("run_id") == run_id and st.get("state") in ("running", "paused", "starting")


@runs_router.get("/{run_id}")
async def get_run(run_id: str, request: Request) -> dict[str, Any]:
    """One row of the runs table."""
    path = _find(request, run_id)
    worker = request.app.state.worker
    return runs.describe_run(path, worker.status() if worker is not None else None)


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
