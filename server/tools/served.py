"""``snakecpg serve`` in a subprocess, and a small client for its REST API.

The benchmarks (:mod:`snakecpg.server.tools.bench`), the long-run check
(:mod:`snakecpg.server.tools.longrun`) and the tests drive the real server this way: free loopback ports, a
wait until it answers, JSON requests, and a clean stop by signal.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import psutil

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(base: str, path: str, timeout_s: float = 10.0) -> tuple[int, bytes]:
    """GET ``base + path``: (HTTP status, body). Raises httpx.HTTPStatusError for 4xx/5xx (its
    ``response.status_code`` says which) and httpx.TransportError when nothing answers."""
    r = httpx.get(base + path, timeout=timeout_s)
    r.raise_for_status()
    return r.status_code, r.content


def get_json(base: str, path: str, timeout_s: float = 10.0) -> Any:
    return json.loads(get(base, path, timeout_s)[1])


def post(base: str, path: str, body: Any = None, timeout_s: float = 10.0) -> Any:
    """POST ``body`` as JSON; the answer's JSON. Raises as :func:`get` does."""
    r = httpx.post(base + path, json=body or {}, timeout=timeout_s)
    r.raise_for_status()
    return r.json()


def put(base: str, path: str, body: Any, timeout_s: float = 10.0) -> Any:
    """PUT ``body`` as JSON; the answer's JSON. Raises as :func:`get` does."""
    r = httpx.put(base + path, json=body, timeout=timeout_s)
    r.raise_for_status()
    return r.json()


def status(base: str) -> dict[str, Any]:
    """``GET /api/status``."""
    return get_json(base, "/api/status")


def wait_until(
    fetch: Callable[[], dict[str, Any]], predicate: Callable[[dict], bool], timeout_s: float = 30.0
) -> dict[str, Any]:
    """Poll ``fetch()`` until ``predicate`` holds for what it returns; AssertionError (with the last
    answer) on timeout."""
    deadline = time.monotonic() + timeout_s
    st: dict[str, Any] = {}
    while time.monotonic() < deadline:
        st = fetch()
        if predicate(st):
            return st
        time.sleep(0.03)
    raise AssertionError(f"status never matched: {st}")


def wait_status(base: str, predicate: Callable[[dict], bool], timeout_s: float = 30.0) -> dict[str, Any]:
    """Poll ``GET /api/status`` until ``predicate`` holds (see :func:`wait_until`)."""
    return wait_until(lambda: status(base), predicate, timeout_s)


def start_server(
    runs_dir: str | Path, *extra: str, capture: bool = True, timeout_s: float = 60.0
) -> tuple[subprocess.Popen, str]:
    """Start ``snakecpg serve`` on free ports with ``runs_dir`` and ``extra`` arguments; return the
    process and the API's base URL once it answers. With ``capture`` its output is kept (read it
    from :func:`stop_server`); otherwise it is discarded."""
    port, viser_port = free_port(), free_port()
    cmd = [
        sys.executable,
        "-m",
        "snakecpg.server.cli",
        "serve",
        "--port",
        str(port),
        "--viser-port",
        str(viser_port),
    ]
    out = subprocess.PIPE if capture else subprocess.DEVNULL
    proc = subprocess.Popen(
        [*cmd, "--runs-dir", str(runs_dir), *extra],
        cwd=PROJECT_ROOT,
        stdout=out,
        stderr=subprocess.STDOUT if capture else subprocess.DEVNULL,
        text=True,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            output = proc.stdout.read() if capture and proc.stdout else ""
            raise RuntimeError(f"snakecpg serve exited early:\n{output}")
        try:
            get(base, "/api/health")
            return proc, base
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("snakecpg serve did not answer in time")


def stop_server(
    proc: subprocess.Popen, sig: int = signal.SIGINT, timeout_s: float = 60.0
) -> tuple[int | None, str]:
    """Send ``sig`` and wait: (exit code, the output it printed if captured). Kills it after
    ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out or ""


def served_rtf(base: str, window_s: float) -> float:
    """The live run's sim seconds per wall second over ``window_s`` (from two status reads)."""
    s0, t0 = status(base)["sim_time_s"], time.perf_counter()
    time.sleep(window_s)
    return (status(base)["sim_time_s"] - s0) / (time.perf_counter() - t0)


def listening_addresses(port: int) -> set[str]:
    """The local IP addresses (``"127.0.0.1"``, ``"::"``, ...) with a TCP socket listening on ``port``,
    from any process of this machine (psutil)."""
    return {
        c.laddr.ip
        for c in psutil.net_connections(kind="tcp")
        if c.status == psutil.CONN_LISTEN and c.laddr and c.laddr.port == port
    }
