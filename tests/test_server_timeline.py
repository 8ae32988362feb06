"""Time travel on the server: a run's logged poses, timeline and curves through the REST API, each
browser's own view state (``/api/views/<key>``), and the viewer drawing a keyed viser client's own
scene from the pose log; then a training process killed mid-run, served afterwards.

One app (real lifespan: viser server + worker, no autostarted run) serves most tests; the run they
all read is a copy of the suite's shared finished run in its runs folder (conftest.FINISHED_RUN:
20 s, friction 1.0 then 0.1 from 10 s).
"""

import inspect
import io
import json
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import FINISHED_CHANGE_S, FINISHED_RUN_S, copy_run, wait_for_status

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.config.validate import from_dict
from snakecpg.learning.record.files import read_metrics
from snakecpg.learning.record.pose_log import POSE_FILE, POSE_MAGIC, PoseLog, read_layout
from snakecpg.learning.studies.tables import shipped_table
from snakecpg.server.live.frames import link_centres
from snakecpg.server.tools.viewer_probe import ReceiveOnlyViewer, decode_viser_frame, is_link_pose

ROOT = Path(__file__).resolve().parent.parent
RUN_S = FINISHED_RUN_S
CHANGE_S = FINISHED_CHANGE_S
DT_S = 0.1
N_LINKS = 10
KEY = "0123456789abcdef0123456789abcdef"
OTHER_KEY = "fedcba9876543210"
MODEL = from_dict(RunConfig, {}).system.model


@pytest.fixture(scope="module")
def client(app_client, finished_run):
    """The app with a finished run in its folder: ``client.run_id``, ``client.metrics``. The runs the
    tests start train at max speed (they must finish or grow quickly; each is over, or paused, by the
    end of its test)."""
    c = app_client(autostart=False, speed=None)
    c.run_id = copy_run(finished_run.run_dir, c.runs_dir).name
    c.metrics = read_metrics(c.runs_dir / c.run_id)
    return c


def step_of(metrics, t_s):
    """Index of the metrics row whose time is ``t_s`` (a logged step's)."""
    (idx,) = np.nonzero(np.abs(metrics["t_s"] - t_s) < 1e-6)
    assert len(idx) == 1, f"no single metrics row at t_s {t_s}"
    return int(idx[0])


def assert_head_matches_metrics(metrics, t_s, head_xy):
    i = step_of(metrics, t_s)
    # 1 mm: the pose log holds qpos as float32 (~1e-6 m here), the reply rounds to 1e-6 m and
    # metrics.csv has 9 significant digits; the neighbouring step is ~50 mm away.
    np.testing.assert_allclose(head_xy, [metrics["head_x_m"][i], metrics["head_y_m"][i]], rtol=0, atol=1e-3)


# ---------------------------------------------------------------------- GET /api/runs/{id}/pose
@pytest.mark.parametrize("t_ask", [0.1, 0.149, 0.151, 5.03, 9.96, 10.04, 15.54, 19.97, 20.0])
def test_pose_is_the_nearest_logged_step_and_matches_metrics(client, t_ask):
    """The answer is the logged step nearest the time asked; its head is metrics.csv's head of that
    step, its friction the step's; 10 links a link length apart, 20 wheels, unit quaternions."""
    m = client.metrics
    r = client.get(f"/api/runs/{client.run_id}/pose", params={"t_s": t_ask})
    assert r.status_code == 200, r.text
    doc = r.json()
    nearest = float(m["t_s"][np.argmin(np.abs(m["t_s"] - t_ask))])
    assert doc["t_s"] == pytest.approx(nearest, abs=1e-6)
    assert doc["step"] == step_of(m, nearest)  # the log has one record per metrics row
    assert_head_matches_metrics(m, doc["t_s"], doc["head_xy"])
    i = step_of(m, doc["t_s"])
    assert doc["friction"] == m["friction"][i] and doc["target_deg"] == m["target_deg"][i]
    links, wheels = np.array(doc["links"]["positions"]), np.array(doc["wheels"]["positions"])
    assert links.shape == (N_LINKS, 3) and wheels.shape == (2 * N_LINKS, 3)
    np.testing.assert_allclose(links[0, :2], doc["head_xy"])
    # Each link body sits at its front joint, one link length behind the previous one (the reply
    # rounds to 1e-6 m, hence 1e-5).
    gaps = np.linalg.norm(np.diff(links, axis=0), axis=1)
    np.testing.assert_allclose(gaps, MODEL.link_length_m, rtol=0, atol=1e-5)
    for part, n in (("links", N_LINKS), ("wheels", 2 * N_LINKS)):
        q = np.array(doc[part]["wxyzs"])
        assert q.shape == (n, 4)
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=1e-5)  # 6-decimal rounding
    assert len(doc["motoneurons_left"]) == len(doc["motoneurons_right"]) > 0


@pytest.mark.parametrize("t_s", ["0.05", "20.2", "-1", "1e9"])
def test_pose_outside_the_run_is_422_naming_the_range(client, t_s):
    """A time outside the logged steps is refused (beyond the 1e-6 s slack), and the answer says the range."""
    r = client.get(f"/api/runs/{client.run_id}/pose", params={"t_s": t_s})
    assert r.status_code == 422, r.text
    (err,) = r.json()["detail"]
    lo, hi = client.metrics["t_s"][0], client.metrics["t_s"][-1]
    assert err["range"] == pytest.approx([lo, hi])
    assert f"[{lo:g}, {hi:g}]" in err["msg"] and err["loc"] == ["query", "t_s"]


@pytest.mark.parametrize("t_s", ["nan", "inf", "-inf", "abc", ""])
def test_pose_with_a_bad_time_is_422(client, t_s):
    """NaN, infinities, text, empty and a missing t_s are validation errors, not 500s or clamped answers."""
    r = client.get(f"/api/runs/{client.run_id}/pose", params={"t_s": t_s})
    assert r.status_code == 422, r.text
    assert client.get(f"/api/runs/{client.run_id}/pose").status_code == 422  # t_s is required


def test_unknown_run_is_404(client):
    """A run id without a folder is 404 for every timeline endpoint and for a view."""
    for path in ("pose?t_s=1", "timeline", "curves"):
        r = client.get(f"/api/runs/20990101-000000-s0-dead/{path}")
        assert r.status_code == 404, (path, r.text)
    r = client.put(f"/api/views/{KEY}", json={"run_id": "20990101-000000-s0-dead", "t_s": 1.0})
    assert r.status_code == 404


def test_a_live_run_is_readable_while_it_grows(client):
    """A run still being written: its timeline says live and grows, its last logged step answers,
    and its bundle holds the pose log cut at a whole record."""
    r = client.post("/api/runs", json={"duration_s": 600.0})
    assert r.status_code == 201, r.text
    live = r.json()["run_id"]

    def timeline():
        return client.get(f"/api/runs/{live}/timeline").json()

    try:
        wait_for(lambda: timeline()["steps"] >= 10, 20.0)
        first = timeline()
        wait_for(lambda: timeline()["steps"] > first["steps"], 20.0)
        later = timeline()
        assert first["live"] is True and later["t_end_s"] > first["t_end_s"]
        assert later["t_start_s"] == pytest.approx(DT_S)
        doc = client.get(f"/api/runs/{live}/pose", params={"t_s": later["t_end_s"]}).json()
        assert doc["t_s"] == pytest.approx(later["t_end_s"], abs=1e-6)
        data = client.get(f"/api/runs/{live}/bundle.zip").content
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            pose = zf.read(f"{live}/{POSE_FILE}")
        (n,) = struct.unpack("<I", pose[8:12])
        record_bytes = json.loads(pose[12 : 12 + n])["record_bytes"]
        assert pose[:8] == POSE_MAGIC and (len(pose) - 12 - n) % record_bytes == 0
        assert (len(pose) - 12 - n) // record_bytes >= later["steps"]
    finally:
        client.post("/api/pause")  # no CPU spent on it by the tests that follow


def test_a_run_without_a_pose_log_is_409(client):
    """Two runs without pose.bin: one run with pose_log off (through the API), one finished run's
    folder copied without it (a run from before pose logs). Both say so; their curves still come."""
    copy = client.runs_dir / (client.run_id + "-old")
    shutil.copytree(client.runs_dir / client.run_id, copy)
    (copy / POSE_FILE).unlink()
    r = client.post("/api/runs", json={"pose_log": False, "duration_s": 2.0})
    assert r.status_code == 201, r.text
    off = r.json()["run_id"]
    wait_for_status(client, lambda s: s["run_id"] == off and s["state"] == "finished")
    assert not (client.runs_dir / off / POSE_FILE).exists()
    for run_id in (off, copy.name):
        for path in ("pose?t_s=1", "timeline"):
            r = client.get(f"/api/runs/{run_id}/{path}")
            assert r.status_code == 409, (run_id, path, r.text)
            assert "no pose log" in r.json()["detail"]
        r = client.put(f"/api/views/{KEY}", json={"run_id": run_id, "t_s": 1.0})
        assert r.status_code == 409 and "no pose log" in r.json()["detail"]
        assert client.get(f"/api/runs/{run_id}/curves").status_code == 200


def test_a_pose_log_deleted_after_it_was_read_is_409_not_500(client):
    """The server keeps a few runs' pose logs open; one deleted under it is a 409, not a crash."""
    copy = client.runs_dir / (client.run_id + "-gone")
    shutil.copytree(client.runs_dir / client.run_id, copy)
    assert client.get(f"/api/runs/{copy.name}/pose?t_s=1").status_code == 200  # read (and cached)
    (copy / POSE_FILE).unlink()
    for path in ("pose?t_s=1", "timeline"):
        r = client.get(f"/api/runs/{copy.name}/{path}")
        assert r.status_code == 409 and "no pose log" in r.json()["detail"], r.text


# ---------------------------------------------------------------------- timeline, curves, bundle
def test_timeline_spans_the_run_and_marks_the_friction_change(client):
    """The timeline spans the logged steps and marks the schedule's friction change at 10 s with 0.1."""
    m = client.metrics
    doc = client.get(f"/api/runs/{client.run_id}/timeline").json()
    assert doc["run_id"] == client.run_id and doc["live"] is False
    assert doc["steps"] == len(m["t_s"]) == round(RUN_S / DT_S)
    assert doc["t_start_s"] == pytest.approx(m["t_s"][0]) and doc["t_end_s"] == pytest.approx(m["t_s"][-1])
    assert doc["initial_friction"] == 1.0 and doc["initial_target_deg"] == 0.0
    (change,) = doc["changes"]
    assert change["kind"] == "friction" and change["value"] == 0.1
    assert abs(change["t_s"] - CHANGE_S) <= DT_S  # within one control step
    # The mark sits where metrics.csv's friction changes: the last step at 1.0 ends at the mark.
    last_high = m["t_s"][m["friction"] == 1.0].max()
    assert change["t_s"] == pytest.approx(last_high, abs=1e-6)


def test_curves_are_downsampled_and_end_at_the_last_row(client):
    """A finished run's curves from its metrics.csv: at most ``points`` points, the first and last
    rows in, values as in the file; points outside [2, 5000] is 422."""
    m = client.metrics
    doc = client.get(f"/api/runs/{client.run_id}/curves", params={"points": 50}).json()
    assert doc["run_id"] == client.run_id and doc["steps"] == len(m["t_s"])
    cols = doc["columns"]
    assert {"t_s", "w1", "w2", "w3", "friction", "heading_deg"} <= set(cols)
    # At most 50 points, plus the last row which is always in.
    assert all(len(v) == len(cols["t_s"]) for v in cols.values())
    assert 40 <= len(cols["t_s"]) <= 51
    assert cols["t_s"][0] == pytest.approx(m["t_s"][0]) and cols["t_s"][-1] == pytest.approx(m["t_s"][-1])
    assert np.all(np.diff(cols["t_s"]) > 0)
    for name in ("w1", "friction"):
        idx = [step_of(m, t) for t in cols["t_s"]]
        np.testing.assert_allclose(cols[name], m[name][idx], rtol=1e-5, atol=1e-12)  # 6 significant digits
    # The page's best w3 beside each point: the shipped table's at that point's friction (1.0, then 0.1).
    table = shipped_table("ideal")  # the default plant's
    assert len(doc["best_w3"]) == len(cols["t_s"])
    for mu, best in zip(cols["friction"], doc["best_w3"], strict=True):
        assert best == pytest.approx(table["best_w3"][table["frictions"].index(mu)], abs=1e-4)
    for points in (1, 0, 100000, "x"):
        r = client.get(f"/api/runs/{client.run_id}/curves", params={"points": points})
        assert r.status_code == 422, (points, r.text)


def test_bundle_holds_the_pose_log(client):
    """bundle.zip of a finished run holds pose.bin and motoneurons.bin byte for byte."""
    r = client.get(f"/api/runs/{client.run_id}/bundle.zip")
    assert r.status_code == 200
    run_dir = client.runs_dir / client.run_id
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        for name in ("pose.bin", "motoneurons.bin"):
            assert zf.read(f"{client.run_id}/{name}") == (run_dir / name).read_bytes()


# ---------------------------------------------------------------------- /api/views/{key}
@pytest.mark.parametrize(
    "key", ["abc", "0123456789abcde", "0123456789ABCDEF", "0123456789abcdeg", "a" * 65, "0123456789abcdef-"]
)
def test_bad_view_keys_are_422(client, key):
    """A view key is 16-64 lower-case hex digits; anything else is refused on GET and PUT."""
    assert client.get(f"/api/views/{key}").status_code == 422
    assert client.put(f"/api/views/{key}", json={"run_id": None}).status_code == 422


def test_a_view_never_set_is_live_and_not_connected(client):
    """A key nobody set shows the live run, and no viser client has it."""
    doc = client.get("/api/views/" + "9" * 40).json()
    assert doc["live"] is True and doc["connected"] is False and doc["pose"] is None and doc["t_s"] is None


@pytest.mark.parametrize(
    "body",
    [
        {"t_s": 20.5},
        {"t_s": 0.0},
        {"t_s": -3},
        {"t_s": "5"},
        {"t_s": 5.0, "rate": 3},
        {"t_s": 5.0, "rate": "10"},
        {"t_s": 5.0, "speed": 2},
        {"t_s": 5.0, "playing": "maybe"},
        {"t_s": 5.0, "playing": "yes"},
        {"t_s": 5.0, "playing": 1},
    ],
)
def test_bad_view_bodies_are_422(client, body):
    """Outside the run (the detail gives the range), wrong types, a rate other than x1/x10, unknown
    fields; the view keeps what it showed."""
    before = client.put(f"/api/views/{OTHER_KEY}", json={"run_id": client.run_id, "t_s": 3.0}).json()
    r = client.put(f"/api/views/{OTHER_KEY}", json={"run_id": client.run_id, **body})
    assert r.status_code == 422, r.text
    t = body.get("t_s")
    if isinstance(t, (int, float)) and set(body) == {"t_s"}:
        (err,) = r.json()["detail"]
        assert err["range"] == pytest.approx([client.metrics["t_s"][0], client.metrics["t_s"][-1]])
    after = client.get(f"/api/views/{OTHER_KEY}").json()
    assert after["t_s"] == before["t_s"] == 3.0 and after["playing"] is False


def test_non_finite_view_time_is_422(client):
    """JSON's NaN / Infinity literals for t_s are refused."""
    for literal in ("NaN", "Infinity"):
        r = client.put(
            f"/api/views/{OTHER_KEY}",
            content=f'{{"run_id": "{client.run_id}", "t_s": {literal}}}',
            headers={"content-type": "application/json"},
        )
        assert r.status_code == 422, r.text


def test_a_held_view_shows_the_nearest_step(client):
    """PUT run R at t (paused): GET shows t, the pose of the logged step nearest it, and the range."""
    r = client.put(f"/api/views/{KEY}", json={"run_id": client.run_id, "t_s": 5.03})
    assert r.status_code == 200, r.text
    time.sleep(0.2)
    doc = client.get(f"/api/views/{KEY}").json()
    assert doc["live"] is False and doc["run_id"] == client.run_id and doc["playing"] is False
    assert doc["t_s"] == 5.03  # held
    assert doc["t_start_s"] == pytest.approx(client.metrics["t_s"][0])
    assert doc["t_end_s"] == pytest.approx(client.metrics["t_s"][-1])
    assert doc["pose"]["t_s"] == pytest.approx(5.0, abs=1e-6)
    assert_head_matches_metrics(client.metrics, doc["pose"]["t_s"], doc["pose"]["head_xy"])
    # Without t_s, a PUT on the same run keeps the time on show.
    assert client.put(f"/api/views/{KEY}", json={"run_id": client.run_id}).json()["t_s"] == 5.03


def test_a_playing_view_advances_at_its_rate_and_pauses_where_it_is(client):
    """At x10 the time on show advances 10 s per wall second (bracketed by the wall times around
    the PUT and the GET: the app runs in this process, on the same perf_counter); a PUT without
    t_s then holds the time on show."""
    t0, rate = 2.0, 10
    t_end = float(client.metrics["t_s"][-1])
    a1 = time.perf_counter()
    body = {"run_id": client.run_id, "t_s": t0, "playing": True, "rate": rate}
    r = client.put(f"/api/views/{KEY}", json=body)
    b1 = time.perf_counter()
    assert r.status_code == 200 and r.json()["playing"] is True and r.json()["rate"] == rate
    time.sleep(1.0)
    c = time.perf_counter()
    doc = client.get(f"/api/views/{KEY}").json()
    d = time.perf_counter()
    lo, hi = min(t_end, t0 + rate * (c - b1)), min(t_end, t0 + rate * (d - a1))
    # 1e-6: the reply's rounding. The bracket holds even if a stalled GET came after the run's end
    # (1.8 s after the PUT): the time on show is clamped there, and so are lo and hi.
    assert lo - 1e-6 <= doc["t_s"] <= hi + 1e-6
    assert doc["t_s"] - t0 >= 5.0  # roughly 10 s after 1 s (at least 10 unless clamped at 20 s)
    assert_head_matches_metrics(client.metrics, doc["pose"]["t_s"], doc["pose"]["head_xy"])

    a2 = time.perf_counter()
    r = client.put(f"/api/views/{KEY}", json={"run_id": client.run_id, "playing": False})
    b2 = time.perf_counter()
    held = r.json()["t_s"]
    lo, hi = min(t_end, t0 + rate * (a2 - b1)), min(t_end, t0 + rate * (b2 - a1))
    assert lo - 1e-6 <= held <= hi + 1e-6
    assert held >= doc["t_s"]
    time.sleep(0.3)
    assert client.get(f"/api/views/{KEY}").json()["t_s"] == held

    r = client.put(f"/api/views/{KEY}", json={"run_id": None})
    assert r.status_code == 200
    doc = client.get(f"/api/views/{KEY}").json()
    assert doc["live"] is True and doc["run_id"] is None and doc["pose"] is None and doc["t_s"] is None


# ---------------------------------------------------------------------- real viser clients
def own(viewer, since):
    """(receive time, message) of every message in ``viewer``'s own scene (owner stamped) since."""
    out = []
    for t, payload in list(viewer.received):
        if t >= since and isinstance(payload, bytes):
            out.extend((t, m) for m in decode_viser_frame(payload) if m.get("owner"))
    return out


def wait_for(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


@pytest.mark.slow  # 2-4 s: the fast suite keeps its 3 minutes
def test_each_browser_view_draws_its_own_timeline(client):
    """Three real viser clients: one with the view key in its websocket path, one with another key
    (left live) and one without. Only the first gets link poses in its own scene: at the pose held,
    then ~30 a second while it plays; going live removes them again. (That the key is found at all
    checks server.panel.websocket_path, which reads viser's private table of connections.)"""
    port = client.app.state.server.viser_port
    run_id = client.run_id
    for key in (KEY, OTHER_KEY):  # both start live (earlier tests may have left them on the run)
        client.put(f"/api/views/{key}", json={"run_id": None})
    with (
        ReceiveOnlyViewer(port, keep=True, camera=True, path=f"/view/{KEY}") as mine,
        ReceiveOnlyViewer(port, keep=True, camera=True, path=f"/view/{OTHER_KEY}") as other,
        ReceiveOnlyViewer(port, keep=True, camera=True) as plain,
    ):
        wait_for(lambda: client.get(f"/api/views/{KEY}").json()["connected"])
        assert client.get(f"/api/views/{OTHER_KEY}").json()["connected"] is True
        start = time.perf_counter()

        # Held at 5.03 s: the snake is drawn (in this browser only) where the log has it at 5.0 s.
        client.put(f"/api/views/{KEY}", json={"run_id": run_id, "t_s": 5.03})
        wait_for(lambda: any(is_link_pose(m, own=True) for _, m in own(mine, start)))
        time.sleep(0.2)
        roots = [
            m for _, m in own(mine, start) if m.get("type") == "SetPositionMessage" and m["name"] == "/snake"
        ]
        pose = client.get(f"/api/runs/{run_id}/pose", params={"t_s": 5.03}).json()
        centre = link_centres(
            np.array(pose["links"]["positions"]), np.array(pose["links"]["wxyzs"]), MODEL
        ).mean(axis=0)
        np.testing.assert_allclose(roots[-1]["position"][:2], centre, rtol=0, atol=1e-5)  # reply: 1e-6 m

        # Playing at x1: a new pose every viewer tick (30 Hz), interpolated between the 10 logged
        # steps a second. The check is the interpolation itself, not a rate a busy machine may miss:
        # the snake's root goes through places between the logged steps' (a view that only moved on
        # each logged step would show none of those).
        put = time.perf_counter()
        client.put(f"/api/views/{KEY}", json={"run_id": run_id, "t_s": 2.0, "playing": True, "rate": 1})
        time.sleep(2.0)
        window = (put + 0.5, put + 2.0)
        poses = [t for t, m in own(mine, put) if is_link_pose(m, own=True) and window[0] <= t <= window[1]]
        played = [
            m["position"][:2]
            for t, m in own(mine, put)
            if m.get("type") == "SetPositionMessage" and m["name"] == "/snake" and window[0] <= t <= window[1]
        ]
        logged = []
        for k in range(20, 61):  # every logged step the 2 s of play can have reached (2.0-6.0 s)
            step = client.get(f"/api/runs/{run_id}/pose", params={"t_s": k / 10}).json()
            links = step["links"]
            logged.append(link_centres(np.array(links["positions"]), np.array(links["wxyzs"]), MODEL).mean(0))
        logged = np.array(logged)
        between = [p for p in played if np.min(np.linalg.norm(logged - np.array(p), axis=1)) > 1e-4]
        assert len(poses) >= 5 and len(between) >= 3, (len(poses), len(played), len(between))

        live = time.perf_counter()
        client.put(f"/api/views/{KEY}", json={"run_id": None})

        def removed():
            return [
                t
                for t, m in own(mine, live)
                if m.get("type") == "RemoveSceneNodeMessage" and m["name"] == "/snake/links"
            ]

        wait_for(removed, 5.0)
        time.sleep(0.5)
        gone = removed()[0]
        assert not [t for t, m in own(mine, gone + 0.2) if is_link_pose(m, own=True)]  # it stopped
        for viewer in (other, plain):
            assert viewer.error is None and viewer.frames > 0
            assert not [m for _, m in own(viewer, 0.0) if is_link_pose(m, own=True)]
        assert mine.error is None
    wait_for(lambda: not client.get(f"/api/views/{KEY}").json()["connected"], 10.0)  # it left


# ---------------------------------------------------------------------- thread safety
def test_concurrent_reads_of_a_growing_log_keep_each_record_once(tmp_path):
    """RunPoses is documented thread-safe and the API reads one from two threads at once (pose_at in
    the threadpool, time_range in the event loop). Here one reader is held (by a line trace, not a
    mock) inside the log's refresh, just before it stores the new records, while a second reader
    refreshes; then the first goes on. Each record must still be there once."""
    from snakecpg.learning.record.pose_log import PoseLogWriter, _Records
    from snakecpg.server.store.poses import RunPoses

    cfg = from_dict(RunConfig, {})
    (tmp_path / "config.json").write_text(json.dumps({"config": {}}))
    (tmp_path / "events.jsonl").write_text("")
    writer = PoseLogWriter(tmp_path, nq=33, n_segments=cfg.system.cpg.n_segments, dt_s=DT_S, mn_every=2)
    for k in range(1, 11):
        writer.add(DT_S * k, np.zeros(33), None)
    writer.close()
    poses = RunPoses(tmp_path)

    code = _Records._refresh.__code__
    lines, first = inspect.getsourcelines(_Records._refresh)
    store = [first + i for i, text in enumerate(lines) if "self._buf[self._n" in text]
    assert store, "the line that stores new records moved: update this test"
    held, release = threading.Event(), threading.Event()

    def local(frame, event, arg):
        if event == "line" and frame.f_lineno == store[0] and not held.is_set():
            held.set()
            release.wait(5.0)
        return local

    def tracer(frame, event, arg):
        return local if frame.f_code is code else None

    def first_reader():
        sys.settrace(tracer)
        try:
            poses.pose_at(1e9)
        finally:
            sys.settrace(None)

    a = threading.Thread(target=first_reader)
    a.start()
    assert held.wait(5.0)
    b = threading.Thread(target=poses.time_range)
    b.start()
    b.join(1.0)  # done, or waiting for a lock the first reader holds (then it goes on afterwards)
    release.set()
    a.join(5.0)
    b.join(5.0)
    times = poses.log.times()
    assert poses.steps() == 10, f"{poses.steps()} records, not 10"
    np.testing.assert_allclose(times, DT_S * np.arange(1, 11), rtol=0, atol=1e-9)


# ---------------------------------------------------------------------- token
def test_views_need_no_token_but_controls_still_do(app_client):
    """With a token: PUT /api/views/<key> (one browser's own view) needs none and is still
    validated; the controls still need it."""
    c = app_client(token="s3cret-timeline", autostart=False)
    r = c.put(f"/api/views/{KEY}", json={"run_id": None})
    assert r.status_code == 200, r.text
    assert r.json()["live"] is True
    assert c.put(f"/api/views/{KEY}", json={"run_id": None, "rate": 3}).status_code == 422  # checked, not 401
    assert c.post("/api/friction", json={"value": 0.5}).status_code == 401
    assert c.post("/api/runs", json={"duration_s": 1.0}).status_code == 401


# ---------------------------------------------------------------------- a killed training process
def test_a_killed_run_keeps_a_readable_pose_log_and_is_served(tmp_path, app_client):
    """SIGKILL a real ``snakecpg train`` mid-run: pose.bin ends on a whole record that agrees with
    metrics.csv, and the app started on the folder lists the run as interrupted and serves its poses."""
    runs = tmp_path / "runs"
    cmd = [
        sys.executable,
        "-m",
        "snakecpg.server.cli",
        "train",
        "--duration-s",
        "300",
        "--runs-dir",
        str(runs),
    ]
    proc = subprocess.Popen(
        [*cmd, "--no-plots", "--quiet"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:

        def records():
            files = list(runs.glob(f"*/{POSE_FILE}"))
            if not files:
                return 0
            try:
                layout = read_layout(files[0], POSE_MAGIC)
            except Exception:  # the header is being written
                return 0
            return (files[0].stat().st_size - layout.header_bytes) // layout.dtype.itemsize

        wait_for(lambda: records() >= 20 or proc.poll() is not None, 60.0)
        assert proc.poll() is None, "the run ended before it was killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    (run_dir,) = runs.iterdir()
    assert not (run_dir / "summary.json").exists()

    log = PoseLog(run_dir)
    times = log.times()
    assert len(times) >= 20
    np.testing.assert_allclose(np.diff(times), DT_S, rtol=0, atol=1e-9)  # every record whole and in order
    last_i, last_t, last_q = log.nearest(times[-1])
    assert last_i == len(times) - 1 and abs(last_t / DT_S - round(last_t / DT_S)) < 1e-6
    assert np.all(np.isfinite(last_q)) and abs(last_q[0]) < 100
    m = read_metrics(run_dir)
    # Both files are written by the same flush (every 0.5 s of wall time), after a step's row and
    # pose record are both collected, so they end on the same step; a kill between the two writes of
    # one flush (microseconds of every 0.5 s) would leave the pose log one batch (<= 0.5 s wall) behind.
    assert -1e-6 <= m["t_s"][-1] - last_t <= 1.0  # metrics.csv holds t_s to 9 digits
    kin_heads = log.head_path()[1]
    common = [step_of(m, t) for t in times]
    np.testing.assert_allclose(kin_heads[:, 0], m["head_x_m"][common], rtol=0, atol=1e-3)

    served = app_client(runs_dir=runs, autostart=False)  # the app (in this process) on the folder
    run_id = run_dir.name
    (row,) = served.get("/api/runs").json()
    assert row["run_id"] == run_id and row["state"] == "interrupted"
    doc = served.get(f"/api/runs/{run_id}/pose?t_s={last_t!r}").json()
    assert doc["t_s"] == pytest.approx(last_t, abs=1e-6) and doc["step"] == last_i
    np.testing.assert_allclose(doc["head_xy"], last_q[:2], rtol=0, atol=1e-5)
    timeline = served.get(f"/api/runs/{run_id}/timeline").json()
    assert timeline["t_end_s"] == pytest.approx(last_t) and timeline["live"] is False
    r = served.get(f"/api/runs/{run_id}/pose?t_s={last_t + 1.0!r}")
    assert r.status_code == 422
    assert r.json()["detail"][0]["range"][1] == pytest.approx(last_t)
