"""``/api/runs/{run_id}/film``: render a run (or a stretch of it) as an mp4 in a background job, follow
it, cancel it; the film itself downloads as ``/api/runs/{run_id}/film.mp4`` (video/mp4) beside the
run's logs and is in its bundle.zip.

The job is :class:`snakecpg.server.store.films.FilmJobs`'s: the film command's own process, at low
priority, one at a time in the server, at most MAX_JOB_FRAMES frames of at most 1280 x 720 px.
Included before the downloads, so ``/api/runs/{run_id}/film`` is not taken for a file.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from snakecpg.learning.studies.film import FILM_FILE, MAX_FPS, FilmError, NoPoseLog, film_plan
from snakecpg.server.api.deps import (
    RUN_ID_PATTERN,
    RunId,
    ServerState,
    State,
    StrictFinite,
    TokenChecked,
    find_run,
)
from snakecpg.server.api.errors import WRITE_ANSWERS, answers, unprocessable
from snakecpg.server.store.films import MAX_JOB_FRAMES, FilmBusy, FilmJob, FilmState

router = APIRouter(prefix="/api/runs", tags=["runs", "films"])

API_FIELDS = {"start_s": "from_s", "end_s": "to_s", "fps": "fps", "size": "width", "ghost": "ghost"}
""":func:`snakecpg.learning.studies.film.film`'s parameters (a FilmError's ``fields``), as this API's."""


class FilmRequest(BaseModel):
    """What to film: a stretch of the run, its rate and size, and another run as a ghost."""

    model_config = ConfigDict(extra="forbid")
    from_s: StrictFinite | None = Field(None, description="start (sim s); null: the pose log's first record")
    to_s: StrictFinite | None = Field(
        None, description="end (sim s); null: the pose log's last record now (a live run's latest)"
    )
    fps: float = Field(
        30.0, gt=0, le=MAX_FPS, strict=True, allow_inf_nan=False, description="frames per sim second"
    )
    width: int = Field(640, ge=16, le=1280, multiple_of=2, strict=True, description="frame width (px), even")
    height: int = Field(480, ge=16, le=720, multiple_of=2, strict=True, description="frame height (px), even")
    ghost: Annotated[str, Field(pattern=RUN_ID_PATTERN, max_length=64)] | None = Field(
        None, description="another run's id: its snake drawn translucent on the same time axis"
    )


class FilmReply(BaseModel):
    """A run's film: the latest job this server ran for it, and the film file in its folder."""

    run_id: str
    state: FilmState | None = Field(description="the latest job's state; null: none since the server started")
    frames_done: int
    frames: int | None = Field(description="the job's frames in all")
    progress: float = Field(description="frames_done / frames, 0 to 1")
    wall_s: float | None = Field(description="seconds the job has run (until it ended)")
    error: str | None = Field(description="why a failed job failed")
    request: FilmRequest | None = Field(description="what the job renders (its stretch filled in)")
    file: str | None = Field(
        description=f"'{FILM_FILE}' when the run folder has a whole film (GET /api/runs/RUN_ID/{FILM_FILE})"
    )
    file_bytes: int | None


def _reply(state: ServerState, run_id: str, job: FilmJob | None) -> FilmReply:
    path = find_run(state, run_id) / FILM_FILE
    size = path.stat().st_size if path.is_file() else None
    if job is None:
        return FilmReply(
            run_id=run_id, state=None, frames_done=0, frames=None, progress=0.0, wall_s=None, error=None,
            request=None, file=FILM_FILE if size is not None else None, file_bytes=size,
        )  # fmt: skip
    return FilmReply(
        run_id=run_id,
        state=job.state,
        frames_done=job.frames_done,
        frames=job.frames,
        progress=round(job.frames_done / job.frames, 4) if job.frames else 0.0,
        wall_s=round(job.wall_s, 3),
        error=job.error,
        request=FilmRequest(**job.request),
        file=FILM_FILE if size is not None else None,
        file_bytes=size,
    )


@router.post(
    "/{run_id}/film",
    dependencies=[TokenChecked],
    status_code=202,
    responses={**answers(401, 404, 409, 422), **WRITE_ANSWERS},
)
async def start_film(run_id: RunId, body: FilmRequest, state: State) -> FilmReply:
    """Start rendering the run (the live one too: up to its latest record) as film.mp4 in its folder,
    in the background; follow it with GET, download it as film.mp4 when its state is "finished".
    422 for a stretch outside the run's pose log or over MAX_JOB_FRAMES frames (naming the field),
    409 while a film renders (one at a time in the server) or for a run without a pose log."""
    run_dir = find_run(state, run_id)
    ghost_dir = find_run(state, body.ghost) if body.ghost is not None else None
    try:
        start, end, frames = await run_in_threadpool(
            film_plan, run_dir, body.from_s, body.to_s, body.fps, (body.width, body.height), MAX_JOB_FRAMES
        )
    except NoPoseLog as exc:
        raise HTTPException(409, exc.detail) from None  # (not the server's path of the folder)
    except FilmError as exc:
        names = [API_FIELDS[f] for f in exc.fields]
        more = f"with {' and '.join(names[1:])}: " if len(names) > 1 else ""
        raise unprocessable(["body", names[0]], more + exc.detail) from None
    request = body.model_dump() | {"from_s": start, "to_s": end}
    try:
        job = state.films.start(run_id, run_dir, request, frames, ghost_dir)
    except FilmBusy as exc:
        raise HTTPException(409, str(exc)) from None
    return _reply(state, run_id, job)


@router.get("/{run_id}/film", responses=answers(404, 422))
async def get_film(run_id: RunId, state: State) -> FilmReply:
    """The run's film job (state, frames done of frames, error) and whether its folder has a film."""
    return _reply(state, run_id, state.films.get(run_id))


@router.delete(
    "/{run_id}/film", dependencies=[TokenChecked], responses={**answers(401, 404, 409, 422), **WRITE_ANSWERS}
)
async def cancel_film(run_id: RunId, state: State) -> FilmReply:
    """Cancel the run's film while it renders (its part file is removed; a film made before stays).
    409 if none renders for this run."""
    find_run(state, run_id)
    job = state.films.cancel(run_id)
    if job is None:
        raise HTTPException(409, f"no film of run {run_id} is rendering")
    return _reply(state, run_id, job)
