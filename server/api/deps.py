"""What the routers share, as FastAPI dependencies: the server's state, the live worker, the run
folders, and the token check.

:class:`ServerState` is built by :func:`snakecpg.server.app.create_app` (``app.state.server``) and completed
by its lifespan (the worker, the viser port); handlers never read ``request.app.state`` themselves but
declare what they need (``state: State``, ``worker: LiveWorker``, ...); run lookups that 404 are
plain functions of the state (:func:`find_run`, :func:`run_poses`).

The token check (:func:`require_token`) is one dependency that both enforces the token and declares
it in the OpenAPI schema: every router or route that changes shared state carries it; a browser's own
timeline view (``PUT /api/views/<key>``) changes nothing shared and does not.
"""

from __future__ import annotations

import hmac
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi import Path as PathParam
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import Field

from snakecpg.learning.config.run import RunConfig
from snakecpg.server.live.status import Status
from snakecpg.server.live.worker import TrainingWorker
from snakecpg.server.store import runs
from snakecpg.server.store.experiments import ExperimentProcesses
from snakecpg.server.store.films import FilmJobs
from snakecpg.server.store.poses import NoPoseLog, RunPoses, RunPosesCache
from snakecpg.server.viewer.views import VIEW_KEY_RE, ViewRegistry

if TYPE_CHECKING:
    from snakecpg.server.settings import Settings


@dataclass
class ServerState:
    """The app's shared objects (one per app)."""

    settings: Settings
    make_config: Callable[[dict[str, Any]], RunConfig]
    """The config of a new run: the server's base config with these overrides (ConfigError if bad)."""
    base_config_dict: dict[str, Any]
    views: ViewRegistry
    experiment_procs: ExperimentProcesses
    poses: RunPosesCache
    films: FilmJobs
    worker: TrainingWorker | None = None
    """The training worker; None until the lifespan has started it."""
    viser_port: int | None = None
    viewer_count: Callable[[], int] = lambda: 0
    """How many browsers the 3D view has now."""

    @property
    def runs_dir(self) -> Path:
        return Path(self.settings.runs_dir)

    def current_status(self) -> Status | None:
        """The worker's status now (the live run), or None before the worker exists."""
        return self.worker.status() if self.worker is not None else None


def server_state(request: Request) -> ServerState:
    return request.app.state.server


State = Annotated[ServerState, Depends(server_state)]


def any_worker(state: State) -> TrainingWorker:
    """The worker, alive or not (its last status and curves stay readable); 503 before it exists."""
    if state.worker is None:
        raise HTTPException(503, "the training worker is not running")
    return state.worker


def live_worker(state: State) -> TrainingWorker:
    """The worker, 503 unless it is alive (commands need it)."""
    worker = state.worker
    if worker is None or not worker.is_alive():
        raise HTTPException(503, "the training worker is not running")
    return worker


AnyWorker = Annotated[TrainingWorker, Depends(any_worker)]
LiveWorker = Annotated[TrainingWorker, Depends(live_worker)]

StrictFinite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
"""A request's number: a JSON number (not a string), finite (every route's NaN/inf check)."""
RUN_ID_PATTERN = runs.RUN_ID_RE.pattern
"""A run's or an experiment's id as the server accepts it (its folder's name)."""
RunId = Annotated[
    str, PathParam(pattern=RUN_ID_PATTERN, max_length=64, description="a run's id (its folder's name)")
]
ExperimentId = Annotated[
    str,
    PathParam(pattern=RUN_ID_PATTERN, max_length=64, description="an experiment's id (its folder's name)"),
]
ViewKey = Annotated[
    str,
    PathParam(
        pattern=VIEW_KEY_RE.pattern,
        min_length=16,
        max_length=64,
        description="one browser's view: 16-64 lower-case hex digits (the page makes 32)",
    ),
]


def find_run(state: ServerState, run_id: str) -> Path:
    """The folder of run ``run_id``; 404 for an unknown or unsafe id."""
    try:
        return runs.run_dir(state.runs_dir, run_id)
    except runs.RunNotFound as exc:
        raise HTTPException(404, str(exc)) from None


def run_poses(state: ServerState, run_id: str) -> RunPoses:
    """Run ``run_id``'s pose log read back as poses; 404 for an unknown run, 409 for one without."""
    try:
        return state.poses.get(find_run(state, run_id))
    except NoPoseLog as exc:
        raise HTTPException(409, str(exc)) from None


def is_live(state: ServerState, run_id: str) -> bool:
    """Whether ``run_id`` is the live run and still going."""
    st = state.current_status()
    return st is not None and st.run_id == run_id and st.state.is_live


_bearer = HTTPBearer(
    auto_error=False,
    description="on a server with a token (one not bound to loopback), every request that changes the "
    "live run, its floor, or starts a run or an experiment needs 'Authorization: Bearer <token>'; "
    "reads and a browser's own view do not",
)
UNAUTHORIZED = "this server needs 'Authorization: Bearer <token>' to change anything"


async def require_token(
    state: State, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> None:
    """401 unless the server has no token or the request carries it (``Authorization: Bearer <token>``,
    compared in constant time, never logged). Runs before the body is validated, so a refused request
    changes nothing."""
    token = state.settings.token
    if not token:
        return
    given = credentials.credentials.encode() if credentials is not None else b""
    if not hmac.compare_digest(given, token.encode()):
        raise HTTPException(401, UNAUTHORIZED, headers={"WWW-Authenticate": 'Bearer realm="snakecpg"'})


TokenChecked = Depends(require_token)
"""Put in a router's or route's ``dependencies`` to guard it."""
