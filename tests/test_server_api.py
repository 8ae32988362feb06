"""The REST API through FastAPI's TestClient, with the real lifespan (viser server + training worker).

One app serves most tests (starting one costs about a second); each test first puts the run in the
state it needs. The app trains at x1 between tests (a core for the tests); a test that needs speed
starts a run at "max" (``running``), set back to x1 after it.
"""

import csv
import io
import json
import time
import zipfile

import pytest
from conftest import wait_for_status
from fastapi.testclient import TestClient

from snakecpg.server.app import create_app
from snakecpg.server.live.pacing import MAX_LAG_S
from snakecpg.server.settings import Settings


def wait_for(client, predicate, timeout=20.0):
    return wait_for_status(client, predicate, timeout)


def events(runs_dir, run_id):
    return [json.loads(line) for line in (runs_dir / run_id / "events.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def client(app_client):
    c = app_client(base_config={"duration_s": 600.0})
    c.first_run = wait_for(c, lambda st: st["state"] == "running")["run_id"]
    return c


@pytest.fixture(scope="module")
def runs_dir(client):
    return client.runs_dir


@pytest.fixture
def running(client):
    """A fresh long run at max speed (x1 again after the test, if it still runs)."""
    r = client.post("/api/runs", json={"seed": 1, "duration_s": 600.0})
    assert r.status_code == 201, r.text
    client.post("/api/speed", json={"factor": "max"})
    yield r.json()["run_id"]
    client.post("/api/speed", json={"factor": 1})  # 409 if the test ended the run: fine


def test_health_info_and_status_advance(client, running):
    assert client.get("/api/health").json() == {"ok": True, "worker_alive": True}
    info = client.get("/api/info").json()
    assert info["viser_port"] > 0 and info["token_required"] is False and info["max_friction"] == 10.0
    st = wait_for(client, lambda st: st["sim_time_s"] > 1.0)
    for key in (
        "run_id",
        "state",
        "sim_time_s",
        "real_time_factor",
        "friction",
        "weights",
        "speed",
        "failure",
    ):
        assert key in st
    assert st["run_id"] == running and st["state"] == "running" and st["speed"] == "max"
    assert set(st["weights"]) == {"w1", "w2", "w3"}
    later = wait_for(client, lambda s: s["sim_time_s"] > st["sim_time_s"] + 1.0)
    assert later["real_time_factor"] > 1.0


def test_friction_change_shows_in_status_and_events_at_the_reported_time(client, running, runs_dir):
    wait_for(client, lambda st: st["sim_time_s"] > 0.5)
    sent = time.perf_counter()
    r = client.post("/api/friction", json={"value": 0.1})
    assert r.status_code == 200, r.text
    reply = r.json()
    assert reply["applied"] is True and reply["value"] == 0.1 and reply["run_id"] == running
    # The change reached the physics after the request was sent (one clock: perf_counter); how soon
    # is measured by `python -m snakecpg.server.tools.bench`, not asserted here.
    assert reply["latency_ms"] >= 0 and reply["applied_monotonic_s"] > sent
    st = client.get("/api/status").json()
    assert st["friction"] == 0.1
    assert st["last_friction_change"]["applies_at_s"] == reply["applies_at_s"]
    change = [e for e in events(runs_dir, running) if e["event"] == "friction_changed"]
    assert change == [
        {
            "t_s": reply["applies_at_s"],
            "event": "friction_changed",
            "friction": 0.1,
            "previous": 1.0,
            "source": "api",
        }
    ]


@pytest.mark.parametrize(
    "body",
    [
        {"value": "0.5"},
        {"value": "NaN"},
        {"value": "inf"},
        {"value": 1e308},
        {"value": -0.0},
        {"value": 0},
        {"value": 11},
        {"value": -1},
        {"value": None},
        {"value": True},
        {"value": [1.0]},
        {},
        {"value": 1.0, "extra": 1},
        "not an object",
    ],
)
def test_bad_friction_is_422_and_the_run_goes_on(client, body):
    st = wait_for(client, lambda st: st["state"] == "running")
    r = client.post("/api/friction", json=body)
    assert r.status_code == 422, r.text
    doc = r.json()
    assert doc["detail"] and doc["message"]
    after = wait_for(client, lambda s: s["sim_time_s"] > st["sim_time_s"])
    assert after["friction"] == st["friction"] and after["state"] == "running"


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_json_literals_are_422(client, literal):
    r = client.post(
        "/api/friction", content=f'{{"value": {literal}}}', headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
    assert "finite" in r.json()["message"]


def test_malformed_json_is_422(client):
    r = client.post("/api/friction", content=b'{"value": ', headers={"content-type": "application/json"})
    assert r.status_code == 422


def test_pause_resume(client, running):
    st = wait_for(client, lambda st: st["sim_time_s"] > 0.3)
    r = client.post("/api/pause")
    assert r.status_code == 200 and r.json()["state"] == "paused"
    frozen = client.get("/api/status").json()["sim_time_s"]
    time.sleep(0.3)
    assert client.get("/api/status").json()["sim_time_s"] == frozen
    # A friction change while paused waits for the next step.
    reply = client.post("/api/friction", json={"value": 0.5}).json()
    assert reply["pending"] is True and reply["applied"] is False and reply["applies_at_s"] == frozen
    r = client.post("/api/resume")
    assert r.status_code == 200 and r.json()["state"] == "running"
    wait_for(client, lambda s: s["sim_time_s"] > frozen + 0.5 and s["friction"] == 0.5)
    assert st["run_id"] == running


@pytest.mark.parametrize(
    "factor, label",
    [(1, "x1"), (10.0, "x10"), (2.5, "x2.5"), ("max", "max")],
)
def test_speed(client, running, factor, label):
    r = client.post("/api/speed", json={"factor": factor})
    assert r.status_code == 200 and r.json()["speed"] == label
    assert client.get("/api/status").json()["speed"] == label


def test_real_time_speed_is_paced(client, running):
    client.post("/api/speed", json={"factor": 10})
    s0 = wait_for(client, lambda st: st["sim_time_s"] > 0)["sim_time_s"]
    t0 = time.perf_counter()
    wait_for(client, lambda st: st["sim_time_s"] >= s0 + 3.0)  # it advances...
    # ...and never faster than 10 sim s per wall s: one step of slack, and the catch-up the pacer
    # allows after a stall of the machine (up to MAX_LAG_S of wall time behind, then re-anchored).
    slack = 0.1 + 10 * MAX_LAG_S
    assert (
        client.get("/api/status").json()["sim_time_s"] - s0 <= 10 * (time.perf_counter() - t0) + slack + 1e-9
    )


@pytest.mark.parametrize(
    "factor", ["0", "-1", "1001", '"fast"', '"MAX"', "null", '"1"', "true", "1e999", "NaN"]
)
def test_bad_speed_is_422(client, factor):
    r = client.post(
        "/api/speed", content=f'{{"factor": {factor}}}', headers={"content-type": "application/json"}
    )
    assert r.status_code == 422


def test_new_run_ends_the_old_one_cleanly(client, running, runs_dir):
    wait_for(client, lambda st: st["sim_time_s"] > 0.3)
    r = client.post(
        "/api/runs",
        json={
            "seed": 7,
            "duration_s": 2.0,
            "friction_schedule": [[0, 1.0], [1.0, 0.1]],
            "target_heading_deg": 30,
            "initial_heading_deg": 10.5,
            "config": {"learner": {"sigma": 0.06}},
        },
    )
    assert r.status_code == 201, r.text
    new_id = r.json()["run_id"]
    assert new_id != running
    old = json.loads((runs_dir / running / "summary.json").read_text())
    assert old["state"] == "stopped"
    assert events(runs_dir, running)[-1]["event"] == "run_ended"
    st = wait_for(client, lambda s: s["state"] == "finished")
    assert st["run_id"] == new_id and st["sim_time_s"] == pytest.approx(2.0) and st["friction"] == 0.1
    doc = json.loads((runs_dir / new_id / "config.json").read_text())
    assert doc["seed"] == 7 and doc["config"]["target_heading_deg"] == 30.0
    assert doc["config"]["learner"]["sigma"] == 0.06 and doc["config"]["initial_heading_deg"] == 10.5
    # A finished run takes no more commands; a new run is the way on.
    assert client.post("/api/friction", json={"value": 0.3}).status_code == 409
    assert client.post("/api/pause").status_code == 409
    r = client.post("/api/runs", json={"friction_schedule": "0:1.0,1000:0.1", "duration_s": 5})
    assert r.status_code == 201


def test_a_new_run_takes_a_preset_under_its_fields(client, runs_dir):
    """``preset`` names a config (configs/<name>.toml): the paper's learner as written, here, with a
    field of the body on top of it."""
    from snakecpg.learning.config.presets import PAPER_EXACT

    body = {"preset": "paper-exact", "duration_s": 2.0, "learner": {"sigma": 0.03}}
    r = client.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    learner = json.loads((runs_dir / r.json()["run_id"] / "config.json").read_text())["config"]["learner"]
    assert learner["sigma"] == 0.03 and learner["drive_rule"] == "paper"
    for name, value in PAPER_EXACT["learner"].items():
        if name != "critic":
            assert learner[name] == value, name
    assert learner["critic"]["bias_feature"] is False


@pytest.mark.parametrize(
    "body, field",
    [
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": "3"}, "seed"),
        ({"duration_s": 0}, "duration_s"),
        ({"duration_s": "NaN"}, "duration_s"),
        ({"friction_schedule": [[0, 20.0]]}, "friction_schedule"),
        ({"friction_schedule": [[5, 1.0]]}, "friction_schedule"),
        ({"friction_schedule": "0:1.0,oops"}, "friction_schedule"),
        ({"friction_schedule": [[0, 1.0, 2.0]]}, "friction_schedule"),
        ({"target_heading_deg": "north"}, "target_heading_deg"),
        ({"config": {"learner": {"sigma": -1}}}, "learner"),
        ({"config": {"no_such_field": 1}}, "no_such_field"),
        ({"colour": "red"}, "colour"),
        ({"preset": "paper"}, "preset"),
        ({"preset": 3}, "preset"),
    ],
)
def test_bad_new_run_is_422_naming_the_field(client, body, field):
    before = client.get("/api/status").json()["run_id"]
    r = client.post("/api/runs", json=body)
    assert r.status_code == 422, r.text
    assert field in json.dumps(r.json()["detail"])
    assert client.get("/api/status").json()["run_id"] == before  # nothing was started


def test_runs_list_and_downloads(client, running, runs_dir):
    wait_for(client, lambda st: st["sim_time_s"] > 1.0)
    rows = client.get("/api/runs").json()
    assert rows[0]["run_id"] == running and rows[0]["current"] is True and rows[0]["state"] == "running"
    assert rows[0]["seed"] == 1 and rows[0]["sim_time_s"] > 0 and rows[0]["started_utc"]
    older = [r for r in rows[1:] if r["state"] == "stopped"]
    assert older  # the runs ended by the `running` fixture
    assert client.get(f"/api/runs/{running}").json()["run_id"] == running

    # A live run's logs download as far as they are on disk (the Trainer flushes metrics.csv every
    # 0.5 s of wall time): complete lines only.
    time.sleep(0.7)
    r = client.get(f"/api/runs/{running}/metrics.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "attachment" in r.headers["content-disposition"]
    assert r.text.endswith("\n")
    rows_csv = list(csv.DictReader(io.StringIO(r.text)))
    assert rows_csv and all(len(row) == 20 for row in rows_csv)
    r = client.get(f"/api/runs/{running}/events.jsonl")
    assert json.loads(r.text.splitlines()[0])["event"] == "run_started"
    assert client.get(f"/api/runs/{running}/config.json").json()["run_id"] == running
    assert client.get(f"/api/runs/{running}/summary.json").status_code == 404  # not written yet

    done = older[0]["run_id"]
    assert client.get(f"/api/runs/{done}/summary.json").json()["state"] == "stopped"
    r = client.get(f"/api/runs/{done}/bundle.zip")
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        names = set(zf.namelist())
        assert {
            f"{done}/{n}" for n in ("metrics.csv", "events.jsonl", "config.json", "summary.json")
        } <= names
        assert zf.read(f"{done}/metrics.csv") == (runs_dir / done / "metrics.csv").read_bytes()
    r = client.get(f"/api/runs/{running}/bundle.zip")
    assert r.status_code == 200


@pytest.mark.parametrize(
    "path",
    [
        "/api/runs/nope/metrics.csv",
        "/api/runs/nope",
        "/api/runs/{run}/passwd",
        "/api/runs/..",
        "/api/runs/../metrics.csv",
        "/api/runs/%2e%2e/metrics.csv",
        "/api/runs/%2E%2E/%2E%2E/etc/passwd",
        "/api/runs/..%2f..%2fetc/metrics.csv",
        "/api/runs/{run}%2f..%2f..%2fconfig.json",
        "/api/runs/{run}/..%2fconfig.json",
        "/api/runs//etc/passwd",
        "/api/runs/%2fetc%2fpasswd/config.json",
        "/api/runs/{run}/%2e%2e%2f%2e%2e%2fpyproject.toml",
        "/api/runs/a%00b/metrics.csv",
    ],
)
def test_unknown_ids_and_traversal_are_refused(client, path):
    # {run}: a real run's folder (the app's first run; whether it still trains does not matter). An id
    # or file name the document's pattern refuses is a 422, a well-formed one the server lacks a 404.
    r = client.get(path.format(run=client.first_run))
    assert r.status_code in (404, 422), (path, r.status_code, r.text[:200])
    assert isinstance(r.json()["detail"], str if r.status_code == 404 else list)
    assert "[project]" not in r.text and "root:" not in r.text


def test_dot_segments_are_resolved_by_the_client_never_reaching_files(client):
    # "/api/runs/<id>/.." is normalised to "/api/runs/" (the runs list) before it is sent.
    r = client.get(f"/api/runs/{client.first_run}/..")
    assert r.status_code == 200 and isinstance(r.json(), list)


def test_body_size_limit(client):
    big = b'{"value": 1.0, "pad": "' + b"x" * 70_000 + b'"}'
    r = client.post("/api/friction", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413

    def chunks():
        yield b'{"value": 1.0, "pad": "'
        for _ in range(20):
            yield b"x" * 8192
        yield b'"}'

    r = client.post("/api/friction", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_foreign_host_and_cross_origin_posts_are_refused(client):
    assert client.get("/api/status", headers={"host": "evil.example"}).status_code == 400
    r = client.post("/api/pause", headers={"origin": "http://evil.example"})
    assert r.status_code == 403
    assert client.get("/api/status").json()["state"] != "paused"


def test_page_and_docs_are_served_without_secrets(client):
    r = client.get("/")
    assert r.status_code == 200 and "<iframe" in r.text and "snakecpg" in r.text
    assert client.get("/app.js").status_code == 200 and client.get("/style.css").status_code == 200
    for script in ("/app.js", "/curves.js"):  # nothing is fetched from anywhere else
        assert "http://" not in client.get(script).text.replace("http://www.w3.org", "")
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    assert {"/api/status", "/api/friction", "/api/runs", "/api/runs/{run_id}/{filename}"} <= set(paths)
    # The status is one typed model, its states an enum; the new-run body lists every config field.
    schemas = spec["components"]["schemas"]
    status_ref = paths["/api/status"]["get"]["responses"]["200"]["content"]["application/json"]["schema"]
    assert status_ref == {"$ref": "#/components/schemas/Status"}
    assert set(schemas["RunState"]["enum"]) >= {"idle", "starting", "running", "paused", "finished", "failed"}
    assert {"learner", "system", "seed", "friction_schedule", "config"} <= set(
        schemas["NewRunRequest"]["properties"]
    )
    assert "sigma" in schemas["LearnerConfigPatch"]["properties"]


# ---------------------------------------------------------------------- token mode
TOKEN = "s3cret-token-for-tests"


@pytest.fixture(scope="module")
def token_client(app_client):
    c = app_client(token=TOKEN, base_config={"duration_s": 600.0})
    wait_for(c, lambda st: st["state"] == "running")
    return c


@pytest.mark.parametrize(
    "method, path, body",
    [
        ("post", "/api/friction", {"value": 0.1}),
        ("post", "/api/pause", None),
        ("post", "/api/resume", None),
        ("post", "/api/speed", {"factor": 1}),
        ("post", "/api/runs", {"seed": 3}),
        ("post", "/api/friction", {"value": "junk"}),  # 401 before validation
    ],
)
@pytest.mark.parametrize("auth", [None, "Bearer wrong", "Basic " + TOKEN, TOKEN, "Bearer"])
def test_token_mode_refuses_unauthorized_changes(token_client, method, path, body, auth):
    before = token_client.get("/api/status").json()
    headers = {"authorization": auth} if auth else {}
    r = getattr(token_client, method)(path, json=body, headers=headers)
    assert r.status_code == 401
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert TOKEN not in r.text
    after = token_client.get("/api/status").json()
    assert (after["run_id"], after["friction"], after["speed"]) == (
        before["run_id"],
        before["friction"],
        before["speed"],
    )
    assert after["state"] == "running"


def test_token_mode_accepts_the_token_and_reads_stay_open(token_client):
    auth = {"authorization": f"Bearer {TOKEN}"}
    assert token_client.get("/api/info").json()["token_required"] is True
    assert token_client.get("/api/runs").status_code == 200
    r = token_client.post("/api/friction", json={"value": 0.2}, headers=auth)
    assert r.status_code == 200 and r.json()["applied"]
    assert token_client.post("/api/friction", json={"value": "junk"}, headers=auth).status_code == 422
    page = token_client.get("/").text + token_client.get("/app.js").text
    assert TOKEN not in page and TOKEN not in json.dumps(token_client.get("/api/info").json())


def test_non_loopback_host_needs_a_token(tmp_path):
    with pytest.raises(ValueError, match="token"):
        create_app(Settings(host="0.0.0.0", runs_dir=tmp_path))
    with pytest.raises(ValueError, match="token"):
        create_app(Settings(host="192.0.2.10", runs_dir=tmp_path, token=""))
    create_app(Settings(host="0.0.0.0", runs_dir=tmp_path, token=TOKEN))  # builds; nothing starts
    assert "s3cret" not in repr(Settings(token=TOKEN))


def test_no_autostart_starts_idle(tmp_path):
    settings = Settings(runs_dir=tmp_path, viser_port=0, autostart=False, plots=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        st = c.get("/api/status").json()
        assert st["state"] == "idle" and st["run_id"] is None
        assert c.post("/api/friction", json={"value": 0.5}).status_code == 409
        assert c.get("/api/runs").json() == []
        r = c.post("/api/runs", json={"duration_s": 1.0})
        assert r.status_code == 201
        wait_for(c, lambda s: s["state"] in ("running", "finished"))
    # Leaving the lifespan closed the run: summary.json is there.
    (run_dir,) = list(tmp_path.iterdir())
    assert (run_dir / "summary.json").exists()
