"""Shared fixtures: the real server as a process, the app in a TestClient, a browser, a viewer.

* ``serve``: starts ``snakecpg serve`` (a real uvicorn + viser process, :mod:`server.served`) on free
  ports; stopped at the end of the test if the test did not stop it.
* ``app_client``: builds the FastAPI app with its real lifespan (viser server + training worker) in
  a TestClient; closed at the end of the module.
* ``browser``: Debian's chromium driven by Playwright (never a downloaded browser); fails, not
  skips, without it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import settings

from server.app import Settings, create_app
from server.bench import CHROMIUM, CHROMIUM_ARGS
from server.served import start_server, stop_server, wait_until

BASE = "http://127.0.0.1"

# Property tests: the suite's default, and a thorough run (HYPOTHESIS_PROFILE=thorough).
settings.register_profile("thorough", max_examples=3000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def serve(tmp_path: Path) -> Iterator[Callable[..., tuple[Any, str]]]:
    """``serve(runs_dir=None, *extra_args)`` -> (process, base URL); runs go to ``tmp_path/runs``
    unless told otherwise."""
    started = []

    def start(runs_dir: Path | None = None, *extra: str) -> tuple[Any, str]:
        proc, base = start_server(runs_dir if runs_dir is not None else tmp_path / "runs", *extra)
        started.append(proc)
        return proc, base

    yield start
    for proc in started:
        if proc.poll() is None:
            stop_server(proc)


@pytest.fixture(scope="module")
def app_client(tmp_path_factory) -> Iterator[Callable[..., TestClient]]:
    """``app_client(**settings)`` -> a TestClient of the app (lifespan running) with its runs in a
    fresh folder (``client.runs_dir``); defaults: viser on port 0, max speed, no plots. Wait for
    a status with :func:`wait_for_status`."""
    stack = []

    def make(**settings: Any) -> TestClient:
        runs = tmp_path_factory.mktemp("runs")
        cfg = Settings(**{"runs_dir": runs, "viser_port": 0, "speed": None, "plots": False, **settings})
        client = TestClient(create_app(cfg), base_url=BASE)
        client.__enter__()
        client.runs_dir = runs
        stack.append(client)
        return client

    yield make
    for client in reversed(stack):
        client.__exit__(None, None, None)


def wait_for_status(client: TestClient, predicate: Callable[[dict], bool], timeout_s: float = 30.0) -> dict:
    """Poll a TestClient's /api/status until ``predicate`` holds (AssertionError on timeout)."""
    return wait_until(lambda: client.get("/api/status").json(), predicate, timeout_s)


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} not found: install it with 'apt-get update && apt-get install -y chromium'")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(
            "Playwright for Python is missing: '.venv/bin/pip install playwright' (not 'playwright install')"
        )
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
