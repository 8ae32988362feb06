"""Load: ten viewer connections plus twenty REST requests a second for a minute, against a real
`snakecpg serve`. No errors, bounded memory, and training keeps at least 0.7 of its idle speed
(measured in the same run, at "max" speed)."""

import json
import threading
import time
import urllib.error
import urllib.request

from test_server_process import get, post, start, status, stop, wait_status

from server.longrun import rss_mb

LOAD_S = 60.0
VIEWERS = 10
REQUESTS_PER_S = 20


def sim_rate(base: str, window_s: float) -> float:
    s0, t0 = status(base)["sim_time_s"], time.perf_counter()
    time.sleep(window_s)
    return (status(base)["sim_time_s"] - s0) / (time.perf_counter() - t0)


def test_ten_viewers_and_twenty_requests_per_second_for_a_minute(tmp_path):
    from websockets.sync.client import connect

    proc, base = start(tmp_path / "runs")
    stop_event = threading.Event()
    errors: list[str] = []
    frames = [0] * VIEWERS
    try:
        viser_port = json.loads(get(base, "/api/info")[1])["viser_port"]
        post(base, "/api/speed", {"factor": "max"})
        wait_status(base, lambda s: s["state"] == "running" and s["sim_time_s"] > 5.0, timeout=60)
        idle_rate = sim_rate(base, 8.0)

        def viewer(i: int) -> None:
            try:
                with connect(
                    f"ws://127.0.0.1:{viser_port}", subprotocols=["viser-v1.1.1"], max_size=None
                ) as ws:
                    while not stop_event.is_set():
                        try:
                            ws.recv(timeout=0.5)
                            frames[i] += 1
                        except TimeoutError:
                            continue
            except Exception as exc:  # noqa: BLE001 - any failure is a finding
                errors.append(f"viewer {i}: {exc!r}")

        def rest_load() -> None:
            run_id = status(base)["run_id"]
            paths = ["/api/status", "/api/runs", "/api/health", f"/api/runs/{run_id}/events.jsonl"]
            k = 0
            next_t = time.perf_counter()
            while not stop_event.is_set():
                try:
                    if k % 10 == 5:
                        post(base, "/api/friction", {"value": 0.1 if (k // 10) % 2 else 1.0})
                    else:
                        code, _ = get(base, paths[k % len(paths)])
                        if code != 200:
                            errors.append(f"GET {paths[k % len(paths)]}: {code}")
                except (urllib.error.URLError, OSError) as exc:
                    errors.append(f"request {k}: {exc!r}")
                k += 1
                next_t += 1.0 / REQUESTS_PER_S
                time.sleep(max(0.0, next_t - time.perf_counter()))
            rest_counts.append(k)

        rest_counts: list[int] = []
        threads = [threading.Thread(target=viewer, args=(i,), daemon=True) for i in range(VIEWERS)]
        threads.append(threading.Thread(target=rest_load, daemon=True))
        for t in threads:
            t.start()
        time.sleep(5.0)
        rss_start = rss_mb(proc.pid)
        frames_start = list(frames)
        loaded_rate = sim_rate(base, LOAD_S - 5.0)
        rss_end = rss_mb(proc.pid)
        frames_end = list(frames)
        stop_event.set()
        for t in threads:
            t.join(10)
    finally:
        stop_event.set()
        code, out = stop(proc)
    assert not errors, errors[:5]
    assert rest_counts and rest_counts[0] >= REQUESTS_PER_S * (LOAD_S - 1)
    per_viewer_hz = [(b - a) / (LOAD_S - 5.0) for a, b in zip(frames_start, frames_end, strict=True)]
    assert min(per_viewer_hz) > 10.0, per_viewer_hz  # every viewer kept receiving the stream
    assert loaded_rate >= 0.7 * idle_rate, (loaded_rate, idle_rate)
    assert rss_end - rss_start < 50.0, (rss_start, rss_end)
    assert code == 0, out
    print(
        f"idle {idle_rate:.1f}x, loaded {loaded_rate:.1f}x ({loaded_rate / idle_rate:.2f}), "
        f"RSS {rss_start:.0f} -> {rss_end:.0f} MB, frames/s per viewer {min(per_viewer_hz):.1f}"
        f"-{max(per_viewer_hz):.1f}"
    )
