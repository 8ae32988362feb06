"""Crash durability: SIGKILL the server (a real `snakecpg serve`) mid-run, start the app again on its
folder. The run is listed as interrupted, its metrics.csv parses completely and reaches to within
about a second of the kill."""

import json
import signal
import time

import pytest

from snakecpg.learning.record.files import read_metrics
from snakecpg.server.tools.served import post, status, wait_status


@pytest.mark.slow  # a real server killed and its folder served again: 11 s (the fast suite keeps 3 min)
def test_sigkill_mid_run_loses_at_most_about_a_second(tmp_path, serve, app_client):
    runs = tmp_path / "runs"
    proc, base = serve(runs)
    # Past 20 s of sim time at max speed (so a kill that lost everything would show), then the
    # last second before the kill at x10, where a second of wall time is 10 s of sim time.
    post(base, "/api/speed", {"factor": "max"})
    st = wait_status(base, lambda s: s["state"] == "running" and s["sim_time_s"] > 20.0, timeout_s=60)
    run_id = st["run_id"]
    post(base, "/api/speed", {"factor": 10})
    time.sleep(1.0)
    sim_at_kill = status(base)["sim_time_s"]
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    run_dir = runs / run_id
    text = (run_dir / "metrics.csv").read_text()
    assert text.endswith("\n")  # no torn last row
    m = read_metrics(run_dir)
    assert len(m["t_s"]) == text.count("\n") - 1
    # At x10, one second of wall time is 10 s of sim time; rows are flushed every 0.5 s.
    assert m["t_s"][-1] >= sim_at_kill - 10.0
    events = [json.loads(x) for x in (run_dir / "events.jsonl").read_text().splitlines()]
    assert events[0]["event"] == "run_started"
    assert not (run_dir / "summary.json").exists()

    restarted = app_client(runs_dir=runs, autostart=False)  # in this process, on the same folder
    rows = restarted.get("/api/runs").json()
    row = next(r for r in rows if r["run_id"] == run_id)
    assert row["state"] == "interrupted"
    r = restarted.get(f"/api/runs/{run_id}/metrics.csv")
    assert r.status_code == 200 and r.text == text
