"""Films and ghosts through the API (issue 34, items 2 and 4): ``/api/runs/{run_id}/film`` (its
checks, the background job, one at a time, cancel, the download and the bundle) and
``/api/views/{key}/ghost`` (its checks, and the viewer drawing the ghost into that browser's scene
only). One app (real lifespan, no autostarted run) with a copy of the suite's finished run (20 s)."""

import io
import time
import zipfile

import imageio.v3 as iio
import pytest
from conftest import copy_run

from snakecpg.server.tools.served import wait_until
from snakecpg.server.tools.viewer_probe import ReceiveOnlyViewer, decode_viser_frame

KEY = "00112233445566778899aabbccddeeff"
OTHER_KEY = "ffeeddccbbaa9988"


@pytest.fixture(scope="module")
def client(app_client, finished_run):
    c = app_client(autostart=False, speed=None)
    c.run_id = copy_run(finished_run.run_dir, c.runs_dir).name
    bare = copy_run(finished_run.run_dir, c.runs_dir, "no-poses")
    for name in ("pose.bin", "motoneurons.bin"):
        (bare / name).unlink()
    return c


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"fps": 0}, "fps"),
        ({"fps": "30"}, "fps"),
        ({"fps": float("inf")}, "fps"),
        ({"width": 641}, "width"),
        ({"width": 1920, "height": 1080}, "width"),
        ({"from_s": 5.0, "to_s": 99.0}, "from_s"),
        ({"from_s": 8.0, "to_s": 4.0}, "from_s"),
        ({"colour": "red"}, "colour"),
        ({"ghost": "../etc"}, "ghost"),
    ],
)
def test_a_bad_film_request_is_a_422_naming_its_field(client, body, field):
    import json

    r = client.post(f"/api/runs/{client.run_id}/film", content=json.dumps(body, allow_nan=True),
                    headers={"content-type": "application/json"})  # fmt: skip
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == ["body", field]
    assert client.get(f"/api/runs/{client.run_id}/film").json()["state"] is None  # nothing started


def test_a_film_over_the_frame_cap_or_of_a_run_without_poses_is_refused(client, monkeypatch):
    import snakecpg.server.api.films as films_api

    monkeypatch.setattr(films_api, "MAX_JOB_FRAMES", 100)
    r = client.post(f"/api/runs/{client.run_id}/film", json={"from_s": 1.0, "to_s": 10.0, "fps": 30})
    assert r.status_code == 422 and "at most 100 frames" in r.json()["detail"][0]["msg"]
    assert client.post("/api/runs/no-poses/film", json={}).status_code == 409
    assert client.post("/api/runs/nobody/film", json={}).status_code == 404
    assert client.post(f"/api/runs/{client.run_id}/film", json={"ghost": "nobody"}).status_code == 404
    assert client.delete(f"/api/runs/{client.run_id}/film").status_code == 409  # none renders
    assert client.get(f"/api/runs/{client.run_id}/film.mp4").status_code == 404  # none made


@pytest.mark.slow  # a Python with MuJoCo and an EGL context renders: about 10 s
def test_a_film_job_renders_one_at_a_time_is_cancelled_and_downloads_as_mp4(client):
    run_id = client.run_id
    body = {"from_s": 2.0, "to_s": 4.0, "fps": 10, "width": 320, "height": 240, "ghost": run_id}
    r = client.post(f"/api/runs/{run_id}/film", json=body)
    assert r.status_code == 202 and r.json()["state"] == "rendering" and r.json()["frames"] == 21
    busy = client.post(f"/api/runs/{run_id}/film", json={})
    assert busy.status_code == 409 and "one film renders at a time" in busy.json()["detail"]
    job = wait_until(lambda: client.get(f"/api/runs/{run_id}/film").json(),
                     lambda j: j["state"] != "rendering", 120.0)  # fmt: skip
    assert job["state"] == "finished" and job["frames_done"] == 21 and job["progress"] == 1.0
    assert job["file"] == "film.mp4" and job["request"]["ghost"] == run_id
    got = client.get(f"/api/runs/{run_id}/film.mp4")
    assert got.status_code == 200 and got.headers["content-type"] == "video/mp4"
    assert iio.imread(got.content, extension=".mp4").shape == (21, 240, 320, 3)
    names = zipfile.ZipFile(io.BytesIO(client.get(f"/api/runs/{run_id}/bundle.zip").content)).namelist()
    assert f"{run_id}/film.mp4" in names

    # A long film, cancelled while it renders: its part file goes, the film made before stays.
    r = client.post(f"/api/runs/{run_id}/film", json={"fps": 30})
    assert r.status_code == 202
    wait_until(lambda: client.get(f"/api/runs/{run_id}/film").json(), lambda j: j["frames_done"] > 0, 60.0)
    cancelled = client.delete(f"/api/runs/{run_id}/film")
    assert cancelled.status_code == 200 and cancelled.json()["state"] == "cancelled"
    time.sleep(1.0)
    assert not (client.runs_dir / run_id / "film.part.mp4").exists()
    assert client.get(f"/api/runs/{run_id}/film").json()["file_bytes"] == len(got.content)


def test_the_ghost_api_checks_its_run_and_the_viewer_draws_it_in_that_browser_only(client):
    assert client.get(f"/api/views/{KEY}/ghost").json() == {
        "key": KEY, "run_id": None, "drawn_t_s": None, "frames": 0
    }  # fmt: skip
    assert client.put(f"/api/views/{KEY}/ghost", json={"run_id": "nobody"}).status_code == 404
    assert client.put(f"/api/views/{KEY}/ghost", json={"run_id": "no-poses"}).status_code == 409
    assert client.put(f"/api/views/{KEY}/ghost", json={"run_id": "a/b"}).status_code == 422
    assert client.put(f"/api/views/{KEY}/ghost", json={}).status_code == 422  # run_id is required
    assert client.put("/api/views/nothex/ghost", json={"run_id": None}).status_code == 422

    port = client.get("/api/info").json()["viser_port"]
    with (
        ReceiveOnlyViewer(port, keep=True, camera=True, path=f"/view/{KEY}") as mine,
        ReceiveOnlyViewer(port, keep=True, camera=True, path=f"/view/{OTHER_KEY}") as other,
    ):
        wait_until(lambda: client.get(f"/api/views/{KEY}").json(), lambda v: v["connected"], 10.0)
        wait_until(lambda: client.get(f"/api/views/{OTHER_KEY}").json(), lambda v: v["connected"], 10.0)
        # This view holds the run at 7.5 s; its ghost (the same run) is drawn there, in it only.
        client.put(f"/api/views/{KEY}", json={"run_id": client.run_id, "t_s": 7.5})
        reply = client.put(f"/api/views/{KEY}/ghost", json={"run_id": client.run_id}).json()
        assert reply["run_id"] == client.run_id
        ghost = wait_until(lambda: client.get(f"/api/views/{KEY}/ghost").json(),
                           lambda g: g["drawn_t_s"] == 7.5, 10.0)  # fmt: skip
        assert ghost["frames"] >= 1
        time.sleep(0.3)
        assert _ghost_nodes(mine) and not _ghost_nodes(other)
        # null takes it away.
        assert client.put(f"/api/views/{KEY}/ghost", json={"run_id": None}).json()["run_id"] is None
    client.put(f"/api/views/{KEY}", json={"run_id": None})


def _ghost_nodes(viewer) -> set[str]:
    names = set()
    for _, payload in list(viewer.received):
        if isinstance(payload, bytes):
            for m in decode_viser_frame(payload):
                name = m.get("name") or ""
                if name.startswith("/ghost"):
                    names.add(name)
    return names
