"""What serving the dashboard costs: ``run_serve_bench()`` (or ``python -m server.bench``).

Measured on the real thing: ``snakecpg serve`` in a subprocess at "max" speed, with one viewer, a
headless Debian chromium page driven by Playwright, showing the dashboard (and so the viser view).

* **training real-time factor**, served with the viewer connected, as a ratio to a headless
  :class:`Trainer` timed in this process just before and just after (same machine, same minute);
  also with no viewer and with a protocol-level viewer (a websocket client that receives everything
  a browser does but renders nothing): the server's own cost, apart from the CPU that a browser
  rendering WebGL in software takes from the same machine;
* **pose update rate reaching the browser**: viser websocket frames received by the page that carry
  a new pose of the snake's links (decoded from viser's wire format), per second;
* **friction-change latency**: wall time from sending ``POST /api/friction`` to the physics change,
  at every speed: the reply carries the server's monotonic clock reading when the control step that
  applies the change began (the same clock as this process's ``time.perf_counter()`` on Linux). The
  round trip (the reply comes after that step) is reported too.

Numbers depend on the machine (and on whatever else it runs): compare ratios from one run.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from learning.bench import time_training
from learning.config import ExperimentConfig

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def headless_rtf(sim_s: float = 20.0) -> float:
    """Real-time factor of a headless Trainer (this process, logging to a temporary folder)."""
    cfg = ExperimentConfig()
    with tempfile.TemporaryDirectory() as runs_dir:
        time_training(cfg, 0.2, runs_dir)  # compile / load the numba kernels outside the timing
        return sim_s / time_training(cfg, sim_s, runs_dir)


class _Api:
    def __init__(self, base: str) -> None:
        self.base = base

    def get(self, path: str) -> Any:
        with urllib.request.urlopen(self.base + path, timeout=30) as r:
            return json.load(r)

    def post(self, path: str, body: dict | None = None) -> Any:
        data = json.dumps(body or {}).encode()
        req = urllib.request.Request(
            self.base + path, data=data, headers={"Content-Type": "application/json"}
        )
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.load(r)

    def served_rtf(self, window_s: float) -> float:
        s0 = self.get("/api/status")["sim_time_s"]
        t0 = time.perf_counter()
        time.sleep(window_s)
        s1 = self.get("/api/status")["sim_time_s"]
        return (s1 - s0) / (time.perf_counter() - t0)


def decode_viser_frame(payload: bytes) -> list[dict]:
    """The messages in one viser 1.1 websocket frame: [u64 raw size][u64 zstd size][zstd msgpack]..."""
    import msgspec
    import zstandard

    raw_size = int.from_bytes(payload[0:8], "little")
    comp_size = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + comp_size], max_output_size=raw_size)
    return msgspec.msgpack.decode(inner).get("messages", [])


def _is_link_pose(message: dict) -> bool:
    return (
        message.get("type") == "SceneNodeUpdateMessage"
        and message.get("name") == "/snake/links"
        and "batched_positions" in (message.get("updates") or {})
    )


def _start_server(runs_dir: str) -> tuple[subprocess.Popen, _Api]:
    port, viser_port = free_port(), free_port()
    cmd = [sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--viser-port", str(viser_port)]
    proc = subprocess.Popen(
        [*cmd, "--runs-dir", runs_dir],
        cwd=Path(__file__).resolve().parent.parent,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    api = _Api(f"http://127.0.0.1:{port}")
    deadline = time.monotonic() + 60
    while True:
        try:
            if api.get("/api/status")["state"] == "running":
                return proc, api
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError("snakecpg serve did not start")
        time.sleep(0.2)


def _ws_viewer_window(viser_port: int, api: _Api, window_s: float) -> dict[str, float]:
    """A protocol-level viewer (a websocket client that reads viser's frames but renders nothing):
    the server's own cost of one viewer, apart from what a browser's rendering costs the machine."""
    import threading

    from websockets.sync.client import connect

    frames: list[tuple[float, bytes]] = []
    stop = threading.Event()

    def read() -> None:
        url = f"ws://127.0.0.1:{viser_port}"
        with connect(url, subprotocols=["viser-v1.1.1"], max_size=None) as ws:
            while not stop.is_set():
                try:
                    frames.append((time.perf_counter(), ws.recv(timeout=0.5)))
                except TimeoutError:
                    continue

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    time.sleep(1.5)
    start = len(frames)
    t0 = time.perf_counter()
    rtf = api.served_rtf(window_s)
    elapsed = time.perf_counter() - t0
    stop.set()
    thread.join(5)
    window = [f for f in frames[start:] if t0 <= f[0] <= t0 + elapsed]
    poses = sum(1 for _, payload in window if any(_is_link_pose(m) for m in decode_viser_frame(payload)))
    return {"served_rtf": rtf, "pose_updates_per_s": poses / elapsed}


def _friction_latency(api: _Api, speeds: list, n: int) -> dict[str, dict[str, float]]:
    out = {}
    for speed in speeds:
        api.post("/api/speed", {"factor": speed})
        time.sleep(0.5)
        round_trips, to_physics = [], []
        for i in range(n):
            t0 = time.perf_counter()
            reply = api.post("/api/friction", {"value": 0.1 if i % 2 == 0 else 1.0})
            round_trips.append((time.perf_counter() - t0) * 1e3)
            # perf_counter is CLOCK_MONOTONIC, one clock for both processes on Linux.
            to_physics.append((reply["applied_monotonic_s"] - t0) * 1e3)
            time.sleep(0.137)  # land at varying phases of the pacing
        label = "max" if speed == "max" else f"x{speed:g}"
        to_physics.sort()
        out[label] = {
            "api_call_to_physics_ms_median": statistics.median(to_physics),
            "api_call_to_physics_ms_p95": to_physics[int(0.95 * (len(to_physics) - 1))],
            "api_call_to_physics_ms_max": to_physics[-1],
            "round_trip_ms_median": statistics.median(round_trips),
            "round_trip_ms_max": max(round_trips),
        }
    return out


def run_serve_bench(
    window_s: float = 10.0,
    headless_sim_s: float = 20.0,
    viewport: tuple[int, int] = (1280, 800),
    friction_changes: int = 20,
) -> dict[str, Any]:
    """Run the measurements described in the module docstring; return them as a dict."""
    from playwright.sync_api import sync_playwright

    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"{CHROMIUM} is missing: apt-get install -y chromium")
    result: dict[str, Any] = {"window_s": window_s, "viewport": list(viewport), "cpus": os.cpu_count()}
    headless_before = headless_rtf(headless_sim_s)
    with tempfile.TemporaryDirectory() as runs_dir:
        proc, api = _start_server(runs_dir)
        try:
            api.post("/api/speed", {"factor": "max"})
            time.sleep(1.0)
            result["served_rtf_no_viewer"] = api.served_rtf(window_s)
            ws_viewer = _ws_viewer_window(api.get("/api/info")["viser_port"], api, window_s)
            result["served_rtf_with_ws_viewer"] = ws_viewer["served_rtf"]
            result["ws_viewer_pose_updates_per_s"] = ws_viewer["pose_updates_per_s"]
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
                page.goto(api.base + "/")
                page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=30000)
                time.sleep(2.0)
                result["served_rtf_with_viewer"] = api.served_rtf(window_s)
                result["viewers_seen_by_server"] = api.get("/api/status")["viewers"]
                page.close()

                # A second page, whose websocket frames are decoded (that costs this process CPU, so
                # it is kept out of the real-time factor window above).
                page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
                frames: list[tuple[float, bytes]] = []

                def on_websocket(ws) -> None:
                    ws.on("framereceived", lambda payload: frames.append((time.perf_counter(), payload)))

                page.on("websocket", on_websocket)
                page.goto(api.base + "/")
                page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=30000)
                page.wait_for_timeout(2000)
                start = len(frames)
                t0 = time.perf_counter()
                page.wait_for_timeout(window_s * 1000)
                elapsed = time.perf_counter() - t0
                window = frames[start:]
                pose_times, total_bytes = [], 0
                for received, payload in window:
                    if not isinstance(payload, bytes):
                        continue
                    total_bytes += len(payload)
                    if any(_is_link_pose(m) for m in decode_viser_frame(payload)):
                        pose_times.append(received)
                gaps = sorted(b - a for a, b in zip(pose_times, pose_times[1:], strict=False))
                result["pose_updates_per_s"] = len(pose_times) / elapsed
                if gaps:
                    result["pose_gap_ms_median"] = gaps[len(gaps) // 2] * 1e3
                    result["pose_gap_ms_p95"] = gaps[int(0.95 * (len(gaps) - 1))] * 1e3
                result["ws_frames_per_s"] = len(window) / elapsed
                result["ws_kbytes_per_s"] = total_bytes / elapsed / 1e3
                result["friction_latency"] = _friction_latency(api, [1.0, 10.0, "max"], friction_changes)
                browser.close()
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
            result["server_exit_code"] = proc.returncode
    headless_after = headless_rtf(headless_sim_s)
    headless = (headless_before + headless_after) / 2
    result["headless_rtf_before"] = headless_before
    result["headless_rtf_after"] = headless_after
    result["ratio_served_with_viewer_to_headless"] = result["served_rtf_with_viewer"] / headless
    result["ratio_served_no_viewer_to_headless"] = result["served_rtf_no_viewer"] / headless
    result["ratio_served_with_ws_viewer_to_headless"] = result["served_rtf_with_ws_viewer"] / headless
    worst = max(v["api_call_to_physics_ms_max"] for v in result["friction_latency"].values())
    result["friction_latency_worst_ms"] = worst
    return result


if __name__ == "__main__":
    print(json.dumps(run_serve_bench(), indent=2))
