"""``GET/PUT /api/views/{key}/ghost``: a second run drawn translucent in one browser's 3D view.

The ghost run's snake is drawn at the sim time the view shows (the live run's latest, or the time on
its timeline), where the ghost's pose log reaches it (:mod:`snakecpg.server.viewer.ghost`): one seed
beside another, or two learners. Like ``PUT /api/views/{key}`` this sets one browser's own view
and changes nothing shared, so it takes no token.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from snakecpg.server.api.deps import RUN_ID_PATTERN, ServerState, State, ViewKey, run_poses
from snakecpg.server.api.errors import WRITE_ANSWERS, answers
from snakecpg.server.viewer.views import Ghost

router = APIRouter(prefix="/api/views", tags=["timeline"])


class GhostRequest(BaseModel):
    """The run to draw as this view's ghost, or none."""

    model_config = ConfigDict(extra="forbid")
    run_id: Annotated[str, Field(pattern=RUN_ID_PATTERN, max_length=64)] | None = Field(
        description="a run with a pose log (the live one too); null: no ghost"
    )


class GhostReply(BaseModel):
    """This view's ghost, and what the 3D view last drew of it."""

    key: str
    run_id: str | None = Field(description="the ghost's run; null: no ghost")
    drawn_t_s: float | None = Field(
        description="the sim time the ghost was last drawn at (s); null: not drawn (no browser with "
        "this key yet, or its pose log does not reach the time on show)"
    )
    frames: int = Field(description="how many times the 3D view has drawn it")


def _reply(state: ServerState, key: str) -> GhostReply:
    ghost = state.views.ghost(key)
    if ghost is None:
        return GhostReply(key=key, run_id=None, drawn_t_s=None, frames=0)
    return GhostReply(key=key, run_id=ghost.run_id, drawn_t_s=ghost.drawn_t_s, frames=ghost.frames)


@router.get("/{key}/ghost", responses=answers(422))
async def get_ghost(key: ViewKey, state: State) -> GhostReply:
    """The run drawn as a ghost in the view with this key, and when it was last drawn."""
    return _reply(state, key)


@router.put("/{key}/ghost", responses={**answers(404, 409, 422), **WRITE_ANSWERS})
async def set_ghost(key: ViewKey, body: GhostRequest, state: State) -> GhostReply:
    """Draw run ``run_id``'s snake translucent in this browser's 3D view, on the time axis of what
    the view shows; null takes the ghost away. 404 for an unknown run, 409 for one without a pose
    log."""
    if body.run_id is None:
        state.views.set_ghost(key, None)
    else:
        poses = run_poses(state, body.run_id)
        state.views.set_ghost(key, Ghost(run_id=poses.run_id, run_dir=poses.run_dir))
    return _reply(state, key)
