"""The live dashboard: a FastAPI app (REST API + the page in web/) and a viser server (the 3D view).

``create_app(settings)`` builds the app; its lifespan owns the viser server (on its own port, bound
to the same host as the API) and the one training worker thread. ``serve(args)`` is ``snakecpg
serve``: one uvicorn worker, no reload; Ctrl-C / SIGTERM end the current run's logs cleanly
(summary.json) before the process exits.

Safety: both servers bind 127.0.0.1 by default. On any other host the server refuses to start
without a token (``--token`` or the ``SNAKECPG_TOKEN`` environment variable); with a token every
state-changing request needs ``Authorization: Bearer <token>`` and viser's controls are left out
(clicking the floor in the 3D view places patches only on a server without a token).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import socket
import sys
from collections.abc import AsyncIterator
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.middleware.trustedhost import TrustedHostMiddleware

from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict, merge, to_dict
from snakecpg.server.api import control, experiments, films, floor, ghosts, placing, runs, status, timeline
from snakecpg.server.api.deps import ServerState
from snakecpg.server.api.errors import APP_ANSWERS, http_error, validation_error
from snakecpg.server.live.worker import TrainingWorker
from snakecpg.server.security import GuardMiddleware
from snakecpg.server.settings import LOOPBACK_NAMES, TOKEN_ENV, Settings, is_loopback, settings_from_args
from snakecpg.server.store.experiments import ExperimentProcesses
from snakecpg.server.store.films import FilmJobs
from snakecpg.server.store.poses import RunPosesCache
from snakecpg.server.viewer.views import ViewRegistry

log = logging.getLogger("snakecpg.server")


def import_anyio_now() -> None:
    """Import every part of anyio (what Starlette runs on) in this thread, now.

    anyio imports its parts lazily, on first use, and its lazy importer parses its own source with
    ``ast`` when a part first loads (so does pytest, rewriting a plugin's modules in the tests).
    CPython 3.11 cannot build Python ASTs in two threads at once ("SystemError: AST constructor
    recursion depth mismatch"), and the server's threads (the event loop, its thread pool, the
    worker) would otherwise meet those first uses concurrently."""
    import importlib
    import pkgutil

    import anyio

    for info in pkgutil.walk_packages(anyio.__path__, "anyio."):
        if "pytest" in info.name:
            continue
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # an optional backend (trio) that is not installed
            continue
        for name in dir(module):
            with contextlib.suppress(Exception):
                getattr(module, name)


import_anyio_now()


def _web_dir() -> Path:
    try:
        return Path(str(resources.files("snakecpg.web")))
    except ModuleNotFoundError:
        # An editable install made before web/ became a package maps only sim, learning and server;
        # its source tree still has the page next to them (reinstall to drop this path).
        return Path(__file__).resolve().parent.parent / "web"


ROUTERS = (
    status.router,
    control.router,
    floor.router,
    floor.read_router,  # before the downloads: /api/runs/{run_id}/floor is not a file
    runs.router,
    timeline.router,  # before the downloads: /api/runs/{run_id}/pose is not a file
    films.router,  # before the downloads: /api/runs/{run_id}/film is not a file
    runs.download_router,
    timeline.views_router,
    placing.router,
    ghosts.router,
    experiments.router,
    experiments.compare_router,
)
"""Every router of :mod:`snakecpg.server.api`, in the order :func:`create_app` includes them."""


WEB_DIR = _web_dir()
"""The dashboard page: package data of the ``web`` package (so a plain ``pip install .`` serves it)."""


def _host_pattern(host: str) -> str:
    """A host name as Starlette's TrustedHostMiddleware compares it (IPv6 literals in brackets)."""
    host = host.strip().lower()
    return f"[{host.strip('[]')}]" if ":" in host else host


def _display_host(host: str) -> str:
    if host in ("0.0.0.0", "::", ""):
        return "127.0.0.1"
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def create_app(settings: Settings) -> FastAPI:
    """The dashboard app. Raises ValueError (before anything starts) for an unsafe or bad setup."""
    if not is_loopback(settings.host) and not settings.token:
        raise ValueError(
            f"refusing to serve on {settings.host!r} (not loopback) without a token: "
            f"pass --token or set {TOKEN_ENV}"
        )
    try:
        base_config = from_dict(RunConfig, settings.base_config)
    except ConfigError as exc:
        raise ValueError(f"config error: {exc}") from None
    base_dict = to_dict(base_config)
    runs_dir = Path(settings.runs_dir)
    allowed = settings.allowed_hosts
    if allowed is None and is_loopback(settings.host):
        allowed = (*LOOPBACK_NAMES, settings.host.strip("[]"))

    def make_config(overrides: dict[str, Any]) -> RunConfig:
        return from_dict(RunConfig, merge(settings.base_config, overrides))

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        import viser

        from snakecpg.server.viewer.viewer import ViserViewer

        runs_dir.mkdir(parents=True, exist_ok=True)
        viser_server = viser.ViserServer(host=settings.host, port=settings.viser_port, verbose=False)
        shared.viser_port = viser_server.get_port()
        print(
            f"snakecpg 3D view (viser): http://{_display_host(settings.host)}:{shared.viser_port}/",
            flush=True,
        )
        viewer = ViserViewer(viser_server, base_config, views=shared.views)
        worker = TrainingWorker(
            runs_dir,
            base_config,
            publisher=viewer,
            autostart=settings.autostart,
            speed=settings.speed,
            plots=settings.plots,
        )
        if not settings.token:
            # viser has no login: clicks in the 3D view may change the floor only without a token.
            viewer.place_by_click(worker.submit)
        shared.viewer_count = lambda: viewer.n_clients
        shared.worker = worker
        app.state.viser = viser_server
        worker.start()
        try:
            yield
        finally:
            # Joining may take a few seconds (closing the run writes summary.json and the plots).
            await asyncio.to_thread(worker.stop)
            await asyncio.to_thread(shared.experiment_procs.stop_all)
            await asyncio.to_thread(shared.films.stop_all)
            viser_server.stop()

    app = FastAPI(
        title="snakecpg dashboard",
        summary="Live CPG-actor-critic training of a wheeled snake robot",
        version="0.1.0",
        lifespan=lifespan,
        responses=APP_ANSWERS,
        # Each operation's id is its handler's name (a generated client's function: download, status).
        generate_unique_id_function=lambda route: route.name,
    )
    shared = ServerState(
        settings=settings,
        make_config=make_config,
        base_config_dict=base_dict,
        views=ViewRegistry(),
        experiment_procs=ExperimentProcesses(),
        poses=RunPosesCache(size=8),
        films=FilmJobs(),
    )
    app.state.server = shared
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(StarletteHTTPException, http_error)
    for router in ROUTERS:
        app.include_router(router)

    @app.middleware("http")
    async def headers(request: Request, call_next):
        response = await call_next(request)
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        # Lets the browser give this page a process of its own, apart from the (busy) viser iframe.
        response.headers.setdefault("Origin-Agent-Cluster", "?1")
        if request.url.path.startswith("/api/"):
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    app.add_middleware(GuardMiddleware, max_body_bytes=settings.max_body_bytes)
    if allowed is not None:  # added last: the outermost, so a foreign Host gets 400 before anything
        app.add_middleware(TrustedHostMiddleware, allowed_hosts=[_host_pattern(h) for h in allowed])
    app.mount("/", StaticFiles(directory=WEB_DIR, html=True), name="web")
    return app


def _bind(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host.strip("[]"), port))
    sock.set_inheritable(True)
    return sock


def serve(args: argparse.Namespace, base_config: dict[str, Any]) -> int:
    """``snakecpg serve``: run the dashboard until Ctrl-C / SIGTERM. Returns the exit status."""
    import uvicorn

    settings = settings_from_args(args, base_config)
    try:
        # Bind first: a taken port fails here, before any run folder is created.
        sock = _bind(settings.host, settings.port)
    except OSError as exc:
        print(f"snakecpg: cannot listen on {settings.host}:{settings.port}: {exc.strerror}", file=sys.stderr)
        return 1
    port = sock.getsockname()[1]
    settings = replace(settings, port=port)
    try:
        app = create_app(settings)
    except ValueError as exc:
        sock.close()
        print(f"snakecpg: {exc}", file=sys.stderr)
        return 2
    handler = logging.StreamHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s:     %(message)s"))
    ours = logging.getLogger("snakecpg")
    ours.addHandler(handler)
    ours.setLevel(logging.INFO)
    # No access log: the page polls the status twice a second. (Tokens travel in headers, never in
    # URLs, so no log line could show one.)
    config = uvicorn.Config(app, log_level="info", workers=1, reload=False, lifespan="on", access_log=False)
    server = uvicorn.Server(config)
    print(f"snakecpg dashboard: http://{_display_host(settings.host)}:{port}/", flush=True)
    # uvicorn shuts down gracefully on SIGINT / SIGTERM (the lifespan closes the run), then re-raises
    # the signal: make that a normal exit.
    previous = signal.signal(signal.SIGTERM, lambda *_: None)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        sock.close()
    print("snakecpg: stopped; the run's logs are closed", file=sys.stderr)
    return 0 if server.started else 1
