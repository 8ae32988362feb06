"""``POST /api/friction``, ``/api/pause``, ``/api/resume``, ``/api/speed``: control of the live run.

Handlers never touch the Trainer: they validate, put a typed command on the worker's queue and wait
(without blocking the event loop) for the worker's answer, which comes between two control steps.
Every route here needs the token when the server has one.
"""

from __future__ import annotations

import asyncio
from concurrent.futures import Future
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from snakecpg.learning.config.run import Friction
from snakecpg.server.api.deps import LiveWorker, State, StrictFinite, TokenChecked
from snakecpg.server.api.errors import WRITE_ANSWERS, answers
from snakecpg.server.api.status import live_status
from snakecpg.server.live.commands import (
    MAX_SPEED_FACTOR,
    Command,
    CommandError,
    Pause,
    Resume,
    SetFriction,
    SetSpeed,
)
from snakecpg.server.live.status import FrictionChange, Status
from snakecpg.server.live.worker import TrainingWorker

REPLY_TIMEOUT_S = 30.0
"""How long a handler waits for the worker (starting a run takes about a second)."""

router = APIRouter(
    prefix="/api",
    tags=["control"],
    dependencies=[TokenChecked],
    responses={**answers(401, 409, 503), **WRITE_ANSWERS},
)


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


async def ask(worker: TrainingWorker, command: Command) -> dict[str, Any]:
    """Submit ``command`` and wait for the worker's answer: 409 if it cannot apply it now, 503 if it
    does not answer within :data:`REPLY_TIMEOUT_S`."""
    future: Future = worker.submit(command)
    try:
        return await asyncio.wait_for(asyncio.wrap_future(future), REPLY_TIMEOUT_S)
    except CommandError as exc:
        raise HTTPException(409, str(exc)) from None
    except TimeoutError:
        raise HTTPException(503, "the training worker did not answer in time") from None


@router.post("/friction", responses=answers(422))
async def set_friction(body: FrictionRequest, worker: LiveWorker) -> FrictionReply:
    """Change the friction from the next control step on. The answer comes once that step has begun
    (so the change has reached the physics) and gives the sim time it applies at; it shows in the
    status and in events.jsonl. While paused, it applies when the run resumes."""
    return FrictionReply(**await ask(worker, SetFriction(body.value, source="api")))


@router.post("/pause")
async def pause(state: State, worker: LiveWorker) -> Status:
    """Stop stepping; the run stays open (409 if no run is in progress)."""
    await ask(worker, Pause())
    return live_status(state)


@router.post("/resume")
async def resume(state: State, worker: LiveWorker) -> Status:
    """Continue a paused run."""
    await ask(worker, Resume())
    return live_status(state)


@router.post("/speed", responses=answers(422))
async def set_speed(body: SpeedRequest, worker: LiveWorker) -> SpeedReply:
    """Pace sim time at ``factor`` x wall time (1 = real time), or "max" (as fast as possible)."""
    factor = None if body.factor == "max" else float(body.factor)
    return SpeedReply(**await ask(worker, SetSpeed(factor)))
