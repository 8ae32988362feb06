"""``/api/runs``: start a new run, the runs table, one run's row, and its log downloads.

A run's pose, timeline and curves are :mod:`snakecpg.server.api.timeline` (included before this router, so
``/api/runs/{run_id}/{filename}`` does not shadow them).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, Field, create_model

from snakecpg.learning.config.presets import PRESETS
from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.schema import patch_model
from snakecpg.learning.config.validate import merge
from snakecpg.learning.record.pose_log import whole_records
from snakecpg.learning.run.states import RunState
from snakecpg.server.api.control import ask
from snakecpg.server.api.deps import LiveWorker, RunId, State, TokenChecked, find_run, is_live
from snakecpg.server.api.errors import WRITE_ANSWERS, answers, config_unprocessable
from snakecpg.server.api.status import live_status
from snakecpg.server.live.commands import NewRun
from snakecpg.server.live.status import Status
from snakecpg.server.store import runs

router = APIRouter(prefix="/api/runs", tags=["runs"])

NewRunRequest = create_model(
    "NewRunRequest",
    __base__=patch_model(RunConfig),
    __doc__="Fields of the new run's RunConfig (every one optional, nested tables partial); the "
    "rest come from the server's config. ``preset`` names a config whose overrides come first; "
    "``config`` may hold overrides too (nested tables), as before.",
    preset=(
        Literal[tuple(PRESETS)] | None,  # type: ignore[valid-type]
        Field(
            None,
            description="a named config applied on top of the server's, under ``config`` and the "
            "fields: a plant (ideal-plant, faithful-plant) or a learner (paper-exact, the paper's "
            "learner as written; paper-learner, w3 by eq. (8)); configs/<name>.toml",
        ),
    ),
    config=(
        dict[str, Any] | None,
        Field(None, description='more overrides as nested tables, e.g. {"learner": {"sigma": 0.06}}'),
    ),
)


class NewRunReply(BaseModel):
    run_id: str
    run_dir: str = Field(description="the run's folder on the server")
    status: Status


class RunRow(BaseModel):
    """One run folder."""

    run_id: str
    started_utc: str | None
    seed: int | None
    duration_s: float | None
    driver: str | None = Field(
        default=None,
        description="who chose the drives, for a run driven through the Gymnasium environment (its "
        "config.json's driver); null: the project's own learner",
    )
    state: RunState | None = Field(description='"interrupted": no summary.json and not the live run')
    sim_time_s: float | None
    failure: str | None
    files: list[str]
    current: bool = Field(description="whether this is the live run")


@router.post(
    "",
    dependencies=[TokenChecked],
    status_code=201,
    responses={**answers(401, 409, 422, 503), **WRITE_ANSWERS},
)
async def new_run(body: NewRunRequest, state: State, worker: LiveWorker) -> NewRunReply:  # type: ignore[valid-type]
    """End the current run cleanly (its summary.json is written) and start a new one. Fields not
    given come from the server's config (the paper's by default). Bad fields: 422 naming them."""
    fields = body.model_dump(exclude_unset=True, exclude={"config", "preset"})
    overrides = merge(merge(PRESETS[body.preset] if body.preset else {}, body.config or {}), fields)
    try:
        config = state.make_config(overrides)
    except ConfigError as exc:
        raise config_unprocessable(exc) from None
    reply = await ask(worker, NewRun(config))
    return NewRunReply(**reply, status=live_status(state))


@router.get("")
async def list_runs(state: State) -> list[RunRow]:
    """Every run folder, newest first: id, start time, state ("interrupted" for a folder without
    summary.json that is not the live run), sim time so far, seed, duration, files."""
    rows = await run_in_threadpool(runs.list_runs, state.runs_dir, state.current_status())
    return [RunRow(**row) for row in rows]


@router.get("/{run_id}", responses=answers(404, 422))
async def get_run(run_id: RunId, state: State) -> RunRow:
    """One row of the runs table."""
    return RunRow(**runs.describe_run(find_run(state, run_id), state.current_status()))


download_router = APIRouter(prefix="/api/runs", tags=["runs"])
"""The downloads: its ``/{run_id}/{filename}`` comes after every other ``/api/runs/{run_id}/...``."""


DOWNLOADS = (*runs.LOG_FILES, *runs.POSE_FILES, runs.FILM_FILE, runs.BUNDLE)
"""What a run's folder serves: its logs, its pose log, its film (``POST /api/runs/{run_id}/film`` makes
it), and bundle.zip (every file of the folder)."""
FileName = Annotated[
    Literal[DOWNLOADS],  # type: ignore[valid-type]
    Path(description="one of the run folder's files: " + ", ".join(DOWNLOADS)),
]


@download_router.get(
    "/{run_id}/{filename}",
    response_class=Response,
    responses={
        200: {
            "description": "the file, as the attachment RUN_ID-FILENAME (a live run's logs up to their last "
            "complete line, its pose log up to its last whole record)",
            "content": {media: {"schema": schema} for media, schema in runs.DOWNLOAD_SCHEMAS.items()},
            "headers": {
                "Content-Disposition": {
                    "description": 'attachment; filename="RUN_ID-FILENAME"',
                    "schema": {"type": "string"},
                }
            },
        },
        **answers(404, 422),
    },
)
async def download(run_id: RunId, filename: FileName, state: State) -> Response:
    """Download one file of a run folder: metrics.csv, events.jsonl, config.json, summary.json,
    floor.csv, pose.bin, motoneurons.bin, film.mp4, or bundle.zip (all of them, the figures and the
    film). 404 for a file the run does not have (yet)."""
    path = find_run(state, run_id)
    live = is_live(state, run_id)
    disposition = {"Content-Disposition": f'attachment; filename="{run_id}-{filename}"'}
    if filename == runs.BUNDLE:
        data = await run_in_threadpool(runs.bundle, path, live)
        return Response(data, media_type=runs.MEDIA_TYPES[filename], headers=disposition)
    file = path / filename
    if not file.is_file():
        raise HTTPException(404, f"{filename} does not exist (yet) for run {run_id}")
    media = runs.MEDIA_TYPES[filename]
    if live and filename in runs.GROWING_FILES:
        data = await run_in_threadpool(runs.read_complete, file)
        return Response(data, media_type=media, headers=disposition)
    if live and filename in runs.POSE_FILES:
        data = await run_in_threadpool(whole_records, file)
        return Response(data, media_type=media, headers=disposition)
    return FileResponse(file, media_type=media, headers=disposition)
