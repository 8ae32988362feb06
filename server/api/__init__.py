"""The REST API: control of the live run, its status and curves, the runs table and log downloads,
time travel, experiments (OpenAPI at /docs; every answer has a declared model).

One router and its models per module: :mod:`~snakecpg.server.api.status`, :mod:`~snakecpg.server.api.control`,
:mod:`~snakecpg.server.api.floor`, :mod:`~snakecpg.server.api.runs`, :mod:`~snakecpg.server.api.timeline`,
:mod:`~snakecpg.server.api.placing`, :mod:`~snakecpg.server.api.experiments`; what they
share comes by FastAPI dependencies (:mod:`~snakecpg.server.api.deps`, the token check among them), the 422
shapes from :mod:`~snakecpg.server.api.errors`. :data:`ROUTERS` is the order
:func:`snakecpg.server.app.create_app` includes them in.
"""

from __future__ import annotations

from snakecpg.server.api import control, experiments, floor, placing, runs, status, timeline
from snakecpg.server.api.control import (
    REPLY_TIMEOUT_S,
    FrictionReply,
    FrictionRequest,
    SpeedReply,
    SpeedRequest,
    StrictFinite,
)
from snakecpg.server.api.deps import require_token
from snakecpg.server.api.errors import config_error_detail, finite_or_str
from snakecpg.server.api.experiments import (
    CompareGroup,
    CompareReply,
    CompareRun,
    ExperimentDetail,
    ExperimentRow,
    ExperimentStart,
    ExperimentStarted,
    ShippedExperiment,
)
from snakecpg.server.api.runs import NewRunReply, NewRunRequest, RunRow
from snakecpg.server.api.status import Health, Info, Limits
from snakecpg.server.api.timeline import (
    VIEWS_PREFIX,
    Change,
    Placement,
    PoseReply,
    TimelineReply,
    ViewReply,
    ViewRequest,
)

ROUTERS = (
    status.router,
    control.router,
    floor.router,
    floor.read_router,  # before the downloads: /api/runs/{run_id}/floor is not a file
    runs.router,
    timeline.router,  # before the downloads: /api/runs/{run_id}/pose is not a file
    runs.download_router,
    timeline.views_router,
    placing.router,
    experiments.router,
    experiments.compare_router,
)
"""Every router, in the order they are included."""

# The names of the single module this package was (users' imports).
status_router = status.router
control_router = control.router
runs_router = runs.router
views_router = timeline.views_router
experiments_router = experiments.router
compare_router = experiments.compare_router
bearer_doc = require_token

__all__ = [
    "ROUTERS",
    "REPLY_TIMEOUT_S",
    "VIEWS_PREFIX",
    "Change",
    "CompareGroup",
    "CompareReply",
    "CompareRun",
    "ExperimentDetail",
    "ExperimentRow",
    "ExperimentStart",
    "ExperimentStarted",
    "FrictionReply",
    "FrictionRequest",
    "Health",
    "Info",
    "Limits",
    "NewRunReply",
    "NewRunRequest",
    "Placement",
    "PoseReply",
    "RunRow",
    "ShippedExperiment",
    "SpeedReply",
    "SpeedRequest",
    "StrictFinite",
    "TimelineReply",
    "ViewReply",
    "ViewRequest",
    "bearer_doc",
    "compare_router",
    "config_error_detail",
    "control_router",
    "experiments_router",
    "finite_or_str",
    "require_token",
    "runs_router",
    "status_router",
    "views_router",
]
