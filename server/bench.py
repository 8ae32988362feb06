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

``python -m server.bench --experiments`` measures what experiments cost (:func:`run_experiment_bench`):
an 8-run experiment's throughput on the local engine with 2 jobs against 1, on Ray (started on this
machine, its start-up included) against local, and the live run's real-time factor while a 1-job
experiment runs beside it against alone.

``python -m server.bench --scrub`` measures time travel instead (:func:`run_scrub_bench`): the live
run's real-time factor at max speed alone, with one browser watching it, and with one browser
scrubbing (playing at x10) a finished run; and, in a window of its own (capturing the frames costs
CPU), the frames of its own timeline view that reach the scrubbing browser per second. Two figures
split the browser's cost from the server's: a protocol-level viewer scrubbing (receives its frames,
renders nothing: the server's own cost), and the scrubbing browser on a core of its own (the server's
threads on CPU 0, Chromium's on CPU 1, against the server alone on CPU 0). Headless Chromium renders
WebGL in software, wanting more than a core while anything moves; on two shared cores it takes that
from the training loop, the same when it only watches the live run.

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

from learning.bench import time_training
from learning.config import ExperimentConfig
from server.served import get_json, post, put, served_rtf, start_server, stop_server, wait_status
from server.viewer_probe import ReceiveOnlyViewer, decode_viser_frame, is_link_pose

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


def headless_rtf(sim_s: float = 20.0) -> float:
    """Real-time factor of a headless Trainer (this process, logging to a temporary folder)."""
    cfg = ExperimentConfig()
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
    import urllib.error

    from server.longrun import rss_mb
    from server.served import get, status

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
            except (urllib.error.URLError, OSError) as exc:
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

    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"{CHROMIUM} is missing: apt-get install -y chromium")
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


def _own_pose_frames(frames: list[tuple[float, bytes]]) -> int:
    """How many of ``frames`` carry a link pose of the receiving browser's own (timeline) scene."""
    return sum(
        1
        for _, payload in frames
        if isinstance(payload, bytes) and any(is_link_pose(m, own=True) for m in decode_viser_frame(payload))
    )


def _page_rtf(base: str, page: Any, window_s: float) -> tuple[float, float, float]:
    """The live run's sim seconds per wall second while ``page`` waits ``window_s`` (Playwright
    delivers its events only while one of its calls waits, so wait in the page, not with
    time.sleep); and the window's start and end (perf_counter)."""
    s0, t0 = get_json(base, "/api/status")["sim_time_s"], time.perf_counter()
    page.wait_for_timeout(window_s * 1000)
    s1, t1 = get_json(base, "/api/status")["sim_time_s"], time.perf_counter()
    return (s1 - s0) / (t1 - t0), t0, t1


def _pin(pids: list[int], cpus: set[int]) -> None:
    """Put every thread of the processes ``pids`` on ``cpus`` (Linux; threads they start later inherit
    it)."""
    for pid in pids:
        try:
            tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
        except OSError:
            continue
        for tid in tids:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(tid, cpus)


def _chromium_pids() -> list[int]:
    """The Chromium processes running (the bench's own headless one)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if b"chromium" in f.read():
                        out.append(int(entry))
            except OSError:
                continue
    return out


def run_scrub_bench(window_s: float = 10.0, viewport: tuple[int, int] = (1280, 800)) -> dict[str, Any]:
    """Time travel's cost: see the module docstring. A 300 s run is trained first (at max speed) to
    be scrubbed; then a 3000 s run trains at max speed while the windows are measured."""
    from playwright.sync_api import sync_playwright

    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"{CHROMIUM} is missing: apt-get install -y chromium")
    result: dict[str, Any] = {"window_s": window_s, "viewport": list(viewport), "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as runs_dir:
        # 300 s: at x10 it plays for 30 s, longer than the two scrubbing windows
        proc, base = start_server(runs_dir, "--duration-s", "300", "--friction-schedule", "0:1.0,150:0.1")
        try:
            wait_status(base, lambda st: st["state"] == "running")
            post(base, "/api/speed", {"factor": "max"})
            finished = wait_status(base, lambda st: st["state"] == "finished", 300)["run_id"]
            post(base, "/api/runs", {"duration_s": 3000})
            time.sleep(2.0)
            result["served_rtf_alone"] = served_rtf(base, window_s)
            # A protocol-level viewer scrubbing (receives its timeline view, renders nothing): the
            # server's own cost of a scrubbing browser, apart from the browser's rendering.
            port = get_json(base, "/api/info")["viser_port"]
            key = os.urandom(16).hex()
            with ReceiveOnlyViewer(port, path=f"/view/{key}", camera=True) as probe:
                time.sleep(1.0)
                put(base, f"/api/views/{key}", {"run_id": finished, "t_s": 0.1, "playing": True, "rate": 10})
                time.sleep(1.0)
                n0 = probe.frames
                t0 = time.perf_counter()
                result["served_rtf_ws_scrubbing"] = served_rtf(base, window_s)
                result["ws_scrub_frames_per_s"] = (probe.frames - n0) / (time.perf_counter() - t0)
                put(base, f"/api/views/{key}", {"run_id": None})
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
                # The frames are counted in a window of their own: Playwright's capture of every
                # websocket frame (sent to this process) costs CPU the real time factors must not pay.
                sockets: list[Any] = []
                page.on("websocket", sockets.append)
                page.goto(base + "/")
                page.frame_locator("#viser").locator("canvas").first.wait_for(timeout=30000)
                page.wait_for_timeout(2000)
                result["served_rtf_browser_live"] = _page_rtf(base, page, window_s)[0]
                page.evaluate(f"watchRun({json.dumps(finished)})")
                page.wait_for_function("() => !tl.live && tl.t !== null && tl.tEnd > 0")
                page.click("#tl-rate button[data-rate='10']")
                page.click("#tl-play")
                page.wait_for_timeout(1000)
                result["served_rtf_browser_scrubbing"] = _page_rtf(base, page, window_s)[0]
                frames: list[tuple[float, bytes]] = []

                def on_frame(payload: bytes) -> None:
                    frames.append((time.perf_counter(), payload))

                for ws in sockets:
                    ws.on("framereceived", on_frame)
                page.wait_for_timeout(1000)
                start = len(frames)
                result["served_rtf_browser_scrubbing_captured"], t0, t1 = _page_rtf(base, page, window_s)
                window = [f for f in frames[start:] if t0 <= f[0] <= t1]
                result["scrub_frames_per_s"] = _own_pose_frames(window) / (t1 - t0)
                result["scrubbed_to_s"] = page.evaluate("tl.t")
                for ws in sockets:
                    ws.remove_listener("framereceived", on_frame)
                own_core = hasattr(os, "sched_setaffinity") and (os.cpu_count() or 1) >= 2
                if own_core:
                    # The browser on a core of its own (as on a machine with more cores, or a browser
                    # elsewhere): the server on CPU 0, Chromium's processes on CPU 1.
                    _pin([proc.pid], {0})
                    _pin(_chromium_pids(), {1})
                    page.evaluate("seek(tl.tStart)")
                    page.wait_for_timeout(1000)
                    result["served_rtf_browser_scrubbing_own_core"] = _page_rtf(base, page, window_s)[0]
                    result["scrubbed_own_core_to_s"] = page.evaluate("tl.t")  # still playing
                browser.close()
            if own_core:
                time.sleep(1.0)
                result["served_rtf_alone_pinned"] = served_rtf(base, window_s)
                _pin([proc.pid], set(range(os.cpu_count() or 1)))
            result["served_rtf_alone_after"] = served_rtf(base, window_s)
        finally:
            stop_server(proc, signal.SIGINT)
    alone = (result["served_rtf_alone"] + result["served_rtf_alone_after"]) / 2
    result["ratio_scrubbing_to_alone"] = result["served_rtf_browser_scrubbing"] / alone
    result["ratio_ws_scrubbing_to_alone"] = result["served_rtf_ws_scrubbing"] / alone
    result["ratio_browser_live_to_alone"] = result["served_rtf_browser_live"] / alone
    if "served_rtf_alone_pinned" in result:
        result["ratio_scrubbing_own_core_to_alone"] = (
            result["served_rtf_browser_scrubbing_own_core"] / result["served_rtf_alone_pinned"]
        )
    result["ratio_scrubbing_to_browser_live"] = (
        result["served_rtf_browser_scrubbing"] / result["served_rtf_browser_live"]
    )
    return result


def run_experiment_bench(run_s: float = 600.0, window_s: float = 15.0) -> dict[str, Any]:
    """See the module docstring: 8 runs of ``run_s`` sim seconds each (seeds 0-7)."""
    from learning.study import parse_study, run_study

    study = parse_study({"name": "bench-8", "base": {"duration_s": run_s}, "grid": {"seed": list(range(8))}})
    result: dict[str, Any] = {"runs": 8, "run_sim_s": run_s, "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        for label, engine, jobs in (
            ("local_jobs1", "local", 1),
            ("local_jobs2", "local", 2),
            ("ray_jobs2", "ray", 2),
        ):
            t0 = time.perf_counter()
            run_study(study, os.path.join(tmp, label), engine=engine, jobs=jobs)
            wall = time.perf_counter() - t0
            result[f"{label}_wall_s"] = wall
            result[f"{label}_runs_per_min"] = 8 * 60.0 / wall
        result["local_jobs2_over_jobs1"] = result["local_jobs1_wall_s"] / result["local_jobs2_wall_s"]
        result["ray_over_local_jobs2"] = result["local_jobs2_wall_s"] / result["ray_jobs2_wall_s"]

        # The live run's speed at max alone, then with a 1-job experiment (started from the API) beside it.
        runs_dir = os.path.join(tmp, "served")
        proc, base = start_server(runs_dir, capture=False)
        try:
            wait_status(base, lambda st: st["state"] == "running")
            post(base, "/api/speed", {"factor": "max"})
            time.sleep(2.0)
            alone = served_rtf(base, window_s)
            started = post(base, "/api/experiments", {"name": "aligned-hold", "seeds": 1, "jobs": 1})
            time.sleep(4.0)  # the experiment's process has started its first run
            beside = served_rtf(base, window_s)
            result["experiment_beside"] = started["experiment_id"]
        finally:
            stop_server(proc, signal.SIGINT)
        result["served_rtf_alone"] = alone
        result["served_rtf_with_experiment"] = beside
        result["ratio_with_experiment_to_alone"] = beside / alone
    return result


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python -m server.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--load", action="store_true", help="only the load measurement (about 80 s)")
    parser.add_argument("--scrub", action="store_true", help="only time travel's cost (about 70 s)")
    parser.add_argument("--experiments", action="store_true", help="only what experiments cost (a few min)")
    parser.add_argument("--run-s", type=float, default=600.0, help="--experiments: sim seconds per run")
    args = parser.parse_args()
    if args.experiments:
        print(json.dumps(run_experiment_bench(run_s=args.run_s), indent=2))
    elif args.scrub:
        print(json.dumps(run_scrub_bench(), indent=2))
    else:
        print(json.dumps(run_load_bench() if args.load else run_serve_bench(), indent=2))
