"""What time travel costs: ``python -m snakecpg.server.tools.bench --scrub`` (:func:`run_scrub_bench`).

The live run's real-time factor at max speed alone, with one browser watching it, and with one
browser scrubbing (playing at x10) a finished run; and, in a window of its own (capturing the frames
costs CPU), the frames of its own timeline view that reach the scrubbing browser per second. Two
figures split the browser's cost from the server's: a protocol-level viewer scrubbing (receives its
frames, renders nothing: the server's own cost), and the scrubbing browser on a core of its own (the
server's threads on CPU 0, Chromium's on CPU 1, against the server alone on CPU 0). Headless Chromium
renders WebGL in software, wanting more than a core while anything moves; on two shared cores it takes
that from the training loop, the same when it only watches the live run.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from typing import Any

from snakecpg.server.tools.browser import CHROMIUM, CHROMIUM_ARGS, chromium_pids, pin, require_chromium
from snakecpg.server.tools.served import (
    get_json,
    post,
    put,
    served_rtf,
    start_server,
    stop_server,
    wait_status,
)
from snakecpg.server.tools.viewer_probe import ReceiveOnlyViewer, decode_viser_frame, is_link_pose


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


def run_scrub_bench(window_s: float = 10.0, viewport: tuple[int, int] = (1280, 800)) -> dict[str, Any]:
    """Time travel's cost: see the module docstring. A 300 s run is trained first (at max speed) to
    be scrubbed; then a 3000 s run trains at max speed while the windows are measured."""
    from playwright.sync_api import sync_playwright

    require_chromium()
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
                    pin([proc.pid], {0})
                    pin(chromium_pids(), {1})
                    page.evaluate("seek(tl.tStart)")
                    page.wait_for_timeout(1000)
                    result["served_rtf_browser_scrubbing_own_core"] = _page_rtf(base, page, window_s)[0]
                    result["scrubbed_own_core_to_s"] = page.evaluate("tl.t")  # still playing
                browser.close()
            if own_core:
                time.sleep(1.0)
                result["served_rtf_alone_pinned"] = served_rtf(base, window_s)
                pin([proc.pid], set(range(os.cpu_count() or 1)))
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
