"""What serving the dashboard costs: ``python -m snakecpg.server.tools.bench`` (:func:`run_serve_bench`).

Measured on the real thing: ``snakecpg serve`` in a subprocess at "max" speed, with one viewer, a
headless Debian chromium page driven by Playwright, showing the dashboard (and so the viser view).

* **training real-time factor**, served with the viewer connected, as a ratio to a headless
  :class:`~snakecpg.learning.run.trainer.Trainer` timed in this process just before and just after (same
  machine, same minute); also with no viewer and with a protocol-level viewer (a websocket client that
  receives everything a browser does but renders nothing): the server's own cost, apart from the CPU that a
  browser rendering WebGL in software takes from the same machine;
* **pose update rate reaching the browser**: viser websocket frames received by the page that carry
  a new pose of the snake's links (decoded from viser's wire format), per second;
* **friction-change latency**: wall time from sending ``POST /api/friction`` to the physics change,
  at every speed: the reply carries the server's monotonic clock reading when the control step that
  applies the change began (the same clock as this process's ``time.perf_counter()`` on Linux). The
  round trip (the reply comes after that step) is reported too.

``--load`` measures the training speed under load (:func:`run_load_bench`); ``--experiments`` what
experiments cost (:mod:`snakecpg.server.tools.bench_experiments`); ``--scrub`` what time travel costs
(:mod:`snakecpg.server.tools.bench_scrub`); ``--film`` what a film rendering beside the run costs it
(:mod:`snakecpg.server.tools.bench_film`).

Numbers depend on the machine (and on whatever else it runs): compare ratios from one run.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import statistics
import subprocess
import tempfile
import time
from collections.abc import Iterator
from typing import Any

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.studies.bench import time_training
from snakecpg.server.tools.browser import CHROMIUM, CHROMIUM_ARGS, require_chromium
from snakecpg.server.tools.served import get_json, post, served_rtf, start_server, stop_server, wait_status
from snakecpg.server.tools.viewer_probe import ReceiveOnlyViewer, decode_viser_frame, is_link_pose


def headless_rtf(sim_s: float = 20.0) -> float:
    """Real-time factor of a headless Trainer (this process, logging to a temporary folder)."""
    cfg = RunConfig()
    with tempfile.TemporaryDirectory() as runs_dir:
        time_training(cfg, 0.2, runs_dir)  # compile / load the numba kernels outside the timing
        return sim_s / time_training(cfg, sim_s, runs_dir)


def _ws_viewer_window(base: str, window_s: float) -> dict[str, float]:
    """A protocol-level viewer (receives viser's frames, renders nothing): the server's own cost of
    one viewer, apart from what a browser's rendering costs the machine."""
    with ReceiveOnlyViewer(get_json(base, "/api/info")["viser_port"], keep=True) as viewer:
        time.sleep(1.5)
        start = len(viewer.received)
        t0 = time.perf_counter()
        rtf = served_rtf(base, window_s)
        elapsed = time.perf_counter() - t0
        window = [f for f in viewer.received[start:] if t0 <= f[0] <= t0 + elapsed]
    poses = sum(1 for _, payload in window if any(is_link_pose(m) for m in decode_viser_frame(payload)))
    return {"served_rtf": rtf, "pose_updates_per_s": poses / elapsed}


def _friction_latency(base: str, speeds: list, n: int) -> dict[str, dict[str, float]]:
    out = {}
    for speed in speeds:
        post(base, "/api/speed", {"factor": speed})
        time.sleep(0.5)
        round_trips, to_physics = [], []
        for i in range(n):
            t0 = time.perf_counter()
            reply = post(base, "/api/friction", {"value": 0.1 if i % 2 == 0 else 1.0})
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


def load(base: str, pid: int, seconds: float, viewers: int = 10, rate_hz: float = 20.0) -> dict[str, Any]:
    """``viewers`` receive-only viewers and ``rate_hz`` REST requests a second (status, runs, health,
    a growing log download, and every tenth a friction change) against the server at ``base`` for
    ``seconds``. Returns the errors seen, the requests sent and answered, each viewer's frames and
    longest gap in the loaded window, the server's resident memory at its start and end (process
    ``pid``) and the run's real-time factor during it."""
    import threading

    import httpx

    from snakecpg.server.tools.longrun import rss_mb
    from snakecpg.server.tools.served import get, status

    errors: list[str] = []
    stop = threading.Event()
    counts = {"sent": 0, "answered": 0}

    def rest_load() -> None:
        run_id = status(base)["run_id"]
        paths = ["/api/status", "/api/runs", "/api/health", f"/api/runs/{run_id}/events.jsonl"]
        k = 0
        next_t = time.perf_counter()
        while not stop.is_set():
            counts["sent"] += 1
            try:
                if k % 10 == 5:
                    post(base, "/api/friction", {"value": 0.1 if (k // 10) % 2 else 1.0})
                else:
                    code, _ = get(base, paths[k % len(paths)])
                    if code != 200:
                        errors.append(f"GET {paths[k % len(paths)]}: {code}")
                counts["answered"] += 1
            except (httpx.HTTPError, OSError) as exc:
                errors.append(f"request {k}: {exc!r}")
            k += 1
            next_t += 1.0 / rate_hz
            time.sleep(max(0.0, next_t - time.perf_counter()))

    probes = [ReceiveOnlyViewer(get_json(base, "/api/info")["viser_port"]).start() for _ in range(viewers)]
    thread = threading.Thread(target=rest_load, daemon=True)
    thread.start()
    settle_s = min(5.0, seconds / 4)  # the viewers' first (full-scene) frames, the first requests
    try:
        time.sleep(settle_s)
        rss_start = rss_mb(pid)
        t0 = time.perf_counter()
        frames_start = [p.frames for p in probes]
        rtf = served_rtf(base, seconds - settle_s)
        t1 = time.perf_counter()
        rss_end = rss_mb(pid)
    finally:
        stop.set()
        thread.join(10)
        for p in probes:
            p.close()
    errors += [f"viewer {i}: {p.error!r}" for i, p in enumerate(probes) if p.error is not None]
    return {
        "seconds_loaded": t1 - t0,
        "errors": errors,
        "requests_sent": counts["sent"],
        "requests_answered": counts["answered"],
        "viewer_frames": [p.frames - f for p, f in zip(probes, frames_start, strict=True)],
        "viewer_max_gap_s": [p.max_gap_s(t0, t1) for p in probes],
        "rss_mb_start": rss_start,
        "rss_mb_end": rss_end,
        "loaded_rtf": rtf,
    }


@contextlib.contextmanager
def serving_at_max_speed(settle_s: float = 1.0) -> Iterator[tuple[subprocess.Popen, str]]:
    """``snakecpg serve`` (runs in a temporary folder) training at max speed: (process, base URL).
    Stopped with SIGINT at the end."""
    with tempfile.TemporaryDirectory() as runs_dir:
        proc, base = start_server(runs_dir, capture=False)
        try:
            wait_status(base, lambda st: st["state"] == "running")
            post(base, "/api/speed", {"factor": "max"})
            time.sleep(settle_s)
            yield proc, base
        finally:
            stop_server(proc, signal.SIGINT)


def run_load_bench(seconds: float = 60.0, viewers: int = 10, rate_hz: float = 20.0) -> dict[str, Any]:
    """Training speed under load: the served run's real-time factor at max speed alone, then with
    :func:`load` (``viewers`` viewers, ``rate_hz`` requests a second), in the same minute."""
    with serving_at_max_speed(settle_s=2.0) as (proc, base):
        idle = served_rtf(base, 8.0)
        result = load(base, proc.pid, seconds, viewers, rate_hz)
    result["idle_rtf"] = idle
    result["ratio_loaded_to_idle"] = result["loaded_rtf"] / idle
    result["viewer_frames_per_s_min"] = min(result["viewer_frames"]) / result["seconds_loaded"]
    return result


def run_serve_bench(
    window_s: float = 10.0,
    headless_sim_s: float = 20.0,
    viewport: tuple[int, int] = (1280, 800),
    friction_changes: int = 20,
) -> dict[str, Any]:
    """Run the measurements described in the module docstring; return them as a dict."""
    from playwright.sync_api import sync_playwright

    require_chromium()
    result: dict[str, Any] = {"window_s": window_s, "viewport": list(viewport), "cpus": os.cpu_count()}
    headless_before = headless_rtf(headless_sim_s)
    with serving_at_max_speed() as (proc, base):
        result["served_rtf_no_viewer"] = served_rtf(base, window_s)
        ws_viewer = _ws_viewer_window(base, window_s)
        result["served_rtf_with_ws_viewer"] = ws_viewer["served_rtf"]
        result["ws_viewer_pose_updates_per_s"] = ws_viewer["pose_updates_per_s"]
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
            page.goto(base + "/")
            page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=30000)
            time.sleep(2.0)
            result["served_rtf_with_viewer"] = served_rtf(base, window_s)
            result["viewers_seen_by_server"] = get_json(base, "/api/status")["viewers"]
            page.close()

            # A second page, whose websocket frames are decoded (that costs this process CPU, so
            # it is kept out of the real-time factor window above).
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
            frames: list[tuple[float, bytes]] = []

            def on_websocket(ws) -> None:
                ws.on("framereceived", lambda payload: frames.append((time.perf_counter(), payload)))

            page.on("websocket", on_websocket)
            page.goto(base + "/")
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
                if any(is_link_pose(m) for m in decode_viser_frame(payload)):
                    pose_times.append(received)
            gaps = sorted(b - a for a, b in zip(pose_times, pose_times[1:], strict=False))
            result["pose_updates_per_s"] = len(pose_times) / elapsed
            if gaps:
                result["pose_gap_ms_median"] = gaps[len(gaps) // 2] * 1e3
                result["pose_gap_ms_p95"] = gaps[int(0.95 * (len(gaps) - 1))] * 1e3
            result["ws_frames_per_s"] = len(window) / elapsed
            result["ws_kbytes_per_s"] = total_bytes / elapsed / 1e3
            result["friction_latency"] = _friction_latency(base, [1.0, 10.0, "max"], friction_changes)
            browser.close()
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
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m snakecpg.server.tools.bench", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--load", action="store_true", help="only the load measurement (about 80 s)")
    parser.add_argument("--scrub", action="store_true", help="only time travel's cost (about 70 s)")
    parser.add_argument("--film", action="store_true", help="only a film's cost to the run beside it (3 min)")
    parser.add_argument("--experiments", action="store_true", help="only what experiments cost (a few min)")
    parser.add_argument("--run-s", type=float, default=600.0, help="--experiments: sim seconds per run")
    args = parser.parse_args()
    if args.experiments:
        from snakecpg.server.tools.bench_experiments import run_experiment_bench

        print(json.dumps(run_experiment_bench(run_s=args.run_s), indent=2))
    elif args.film:
        from snakecpg.server.tools.bench_film import run_film_bench

        print(json.dumps(run_film_bench(), indent=2))
    elif args.scrub:
        from snakecpg.server.tools.bench_scrub import run_scrub_bench

        print(json.dumps(run_scrub_bench(), indent=2))
    else:
        print(json.dumps(run_load_bench() if args.load else run_serve_bench(), indent=2))
