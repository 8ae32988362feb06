"""The floor's patches in the 3D view, on a real viser server (port 0): drawn as the live floor says,
coloured like the trail, redrawn only when they change; a browser that scrubs a run's timeline sees
that run's floor as it was at the time on show; a click on the floor places the page's patch only
when that browser asked for it, shows the live run, and the server has no token."""

import math
import time
from concurrent.futures import Future

import numpy as np
import pytest
import viser
from conftest import wait_for_status

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.config.validate import from_dict
from snakecpg.learning.record.files import read_events
from snakecpg.learning.run.trainer import Trainer
from snakecpg.server.live.commands import ChangeFloor
from snakecpg.server.tools.viewer_probe import ReceiveOnlyViewer, decode_viser_frame
from snakecpg.server.viewer.floor import LIVE_ROOT, PATCH_OPACITY, patch_shapes
from snakecpg.server.viewer.meshes import yaw_wxyz
from snakecpg.server.viewer.placing import CLICK_SOURCE, ClickPlacer, floor_point
from snakecpg.server.viewer.viewer import SCRUB_FLOOR_ROOT, ViserViewer
from snakecpg.server.viewer.views import ViewRegistry, ViewState
from snakecpg.sim.floor import MAX_PATCH_CENTRE_M, MAX_PATCHES, Patch
from snakecpg.sim.render import friction_rgb

KEY = "00112233445566778899aabbccddeeff"
TRAIL_Z_M = 0.002  # server/viewer/scene.py draws the trail at this height
RECT = {"id": 0, "shape": "rect", "x_m": 1.0, "y_m": -0.5, "size_x_m": 2.0, "size_y_m": 0.4}
RECT |= {"angle_deg": 30.0, "radius_m": 0.5, "friction": 0.05}
DISC = {"id": 3, "shape": "disc", "x_m": -1.0, "y_m": 2.0, "size_x_m": 1.0, "size_y_m": 1.0}
DISC |= {"angle_deg": 0.0, "radius_m": 0.7, "friction": 2.0}
OVER = {**RECT, "id": 5, "x_m": 1.2, "angle_deg": 0.0, "friction": 1.0}


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def wait_for(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("timed out")


# ---------------------------------------------------------------------- the live floor
def test_patches_are_drawn_where_the_floor_has_them_coloured_like_the_trail(server):
    viewer = ViserViewer(server, RunConfig())
    viewer.floor([RECT, DISC, OVER])
    nodes = viewer.floor_patches.nodes
    assert list(nodes) == [f"{LIVE_ROOT}/p0", f"{LIVE_ROOT}/p3", f"{LIVE_ROOT}/p5"]
    rect, disc, over = nodes.values()
    assert isinstance(rect, viser.BoxHandle) and isinstance(over, viser.BoxHandle)
    assert isinstance(disc, viser.CylinderHandle)
    # One colour map for the trail and the patches: ice orange, carpet towards purple, 1.0 blue.
    for node, patch in zip((rect, disc, over), (RECT, DISC, OVER), strict=True):
        assert tuple(node.color) == tuple(int(c) for c in friction_rgb(patch["friction"])[0])
        assert node.opacity == PATCH_OPACITY < 1.0  # see-through: the grid shows under it
        np.testing.assert_allclose(node.position[:2], (patch["x_m"], patch["y_m"]))
    assert tuple(rect.color) == (235, 120, 30) and tuple(over.color) == (40, 110, 220)
    # A rectangle keeps its size and turns by its angle about +z; a disc keeps its radius.
    assert tuple(rect.dimensions[:2]) == (2.0, 0.4)
    np.testing.assert_allclose(rect.wxyz, yaw_wxyz(math.radians(30.0)), atol=1e-12)
    assert disc.radius == 0.7
    # Thin, flat, above the floor and under the trail; each later patch a little higher (on top).
    heights = [node.position[2] for node in (rect, disc, over)]
    thickness = rect.dimensions[2]
    assert 0 < thickness <= 0.001 and disc.height == thickness
    assert heights == sorted(heights) and len(set(heights)) == 3
    assert heights[0] - thickness / 2 > 0
    top_of_last = (
        patch_shapes([{**RECT, "id": i} for i in range(MAX_PATCHES)])[-1].position[2] + thickness / 2
    )
    assert top_of_last < TRAIL_Z_M


def test_the_floor_is_redrawn_only_when_it_changes(server):
    viewer = ViserViewer(server, RunConfig())
    floor = viewer.floor_patches
    viewer.floor([RECT, DISC])
    first = floor.nodes
    viewer.floor([dict(RECT), dict(DISC)])  # the same patches again (the worker sends copies)
    assert floor.redraws == 1 and floor.nodes == first
    moved = {**DISC, "x_m": 4.0}
    viewer.floor([moved])  # a move and a removal: the old nodes go, the new ones come
    assert floor.redraws == 2 and list(floor.nodes) == [f"{LIVE_ROOT}/p3"]
    assert all(node._impl.removed for node in first.values())
    assert floor.nodes[f"{LIVE_ROOT}/p3"].position[0] == 4.0
    # A browser joining now is sent only the floor as it is.
    with ReceiveOnlyViewer(server.get_port(), keep=True) as probe:
        wait_for(lambda: any(m.get("name") == f"{LIVE_ROOT}/p3" for m in probe.messages()))
        names = {
            m.get("name") for m in probe.messages() if str(m.get("name", "")).startswith(LIVE_ROOT + "/")
        }
    assert names == {f"{LIVE_ROOT}/p3"}
    viewer.floor([])  # uniform again
    assert floor.nodes == {} and floor.redraws == 3


# ---------------------------------------------------------------------- a run's floor in its timeline
@pytest.fixture(scope="module")
def floor_run(tmp_path_factory):
    """A 3 s run whose floor changes: a rectangle of ice from the start (config), a carpet disc added
    at 1.0 s, the rectangle removed at 2.0 s."""
    cfg = from_dict(
        RunConfig, {"duration_s": 3.0, "seed": 0, "floor_patches": "rect x=5 y=0 w=1 h=1 mu=0.05"}
    )
    trainer = Trainer(cfg, runs_dir=tmp_path_factory.mktemp("floor-run"), plots=False)
    for _ in range(10):
        trainer.step()
    trainer.plant.floor.request("add", Patch("disc", x_m=-3.0, y_m=0.0, radius_m=0.5, friction=2.0))
    for _ in range(10):
        trainer.step()
    trainer.plant.floor.request("remove", patch_id=0)
    while not trainer.plant.finished:
        trainer.step()
    trainer.close()
    changes = [e["t_s"] for e in read_events(trainer.plant.run_dir) if e.get("event") == "floor_changed"]
    assert changes == pytest.approx([1.0, 2.0])
    return trainer.plant.run_dir


def own_messages(probe):
    """The messages of ``probe``'s own scene (viser stamps the owner)."""
    out = []
    for _, payload in list(probe.received):
        out.extend(m for m in decode_viser_frame(payload) if m.get("owner"))
    return out


def test_a_timeline_view_shows_the_runs_floor_as_it_was(server, floor_run):
    registry = ViewRegistry()
    viewer = ViserViewer(server, RunConfig(), views=registry)
    live = {**RECT, "id": 9, "friction": 10.0}
    viewer.floor([live])  # the live run's floor: something else
    run_id = floor_run.name

    def show(t_s):
        registry.set(ViewState(key=KEY, run_id=run_id, run_dir=floor_run, t_anchor_s=t_s))
        viewer.tick(time.perf_counter())
        (scrub,) = viewer._scrubs.values()
        return scrub.floor

    with ReceiveOnlyViewer(server.get_port(), keep=True, camera=True, path=f"/view/{KEY}") as probe:
        wait_for(lambda: [v for v in viewer.panel.views() if v.key == KEY])
        floor = show(0.55)
        assert [(p["id"], p["shape"], p["friction"]) for p in floor.shown] == [(0, "rect", 0.05)]
        assert list(floor.nodes) == [f"{SCRUB_FLOOR_ROOT}/p0"]
        assert show(0.75).redraws == 1  # the same floor at another time: not drawn again
        assert [p["id"] for p in show(1.55).shown] == [0, 1]
        disc = show(2.55)
        assert [(p["id"], p["shape"], p["friction"]) for p in disc.shown] == [(1, "disc", 2.0)]
        assert tuple(disc.nodes[f"{SCRUB_FLOOR_ROOT}/p1"].color) == tuple(
            int(c) for c in friction_rgb(2.0)[0]
        )
        assert disc.redraws == 3
        assert show(0.2).shown[0]["id"] == 0  # and back
        # Drawn into this browser's own scene, the live floor hidden there (and only there).
        wait_for(lambda: any(m.get("name") == f"{SCRUB_FLOOR_ROOT}/p0" for m in own_messages(probe)))
        mine = [m for m in own_messages(probe) if m.get("name") == LIVE_ROOT]
        assert [m["type"] for m in mine] == ["FrameMessage", "SetSceneNodeVisibilityMessage"]
        assert mine[-1]["visible"] is False
        assert viewer.floor_patches.shown == [live]

        registry.set(ViewState(key=KEY))  # back to live: its own floor goes, the live one shows again
        viewer.tick(time.perf_counter())
        assert viewer._scrubs == {}
        wait_for(
            lambda: [
                m
                for m in own_messages(probe)
                if m["type"] == "RemoveSceneNodeMessage" and m["name"] == LIVE_ROOT
            ]
        )


# ---------------------------------------------------------------------- placing by clicking
@pytest.mark.parametrize(
    ("origin", "direction", "expected"),
    [
        ((1.0, 2.0, 3.0), (0.0, 0.0, -1.0), (1.0, 2.0)),
        ((0.0, 0.0, 1.0), (1.0, 0.0, -1.0), (1.0, 0.0)),
        ((-0.7, -1.1, 0.8), (0.7, 1.1, -0.8), (0.0, 0.0)),
        ((0.0, 0.0, 1.0), (0.12344, 0.0, -1.0), (0.123, 0.0)),  # to the mm
        ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), None),  # along the horizon
        ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), None),  # up
        ((0.0, 0.0, -1.0), (0.0, 0.0, -1.0), None),  # from under the floor
        ((0.0, 0.0, 1.0), (1.0, 0.0, -1e-9), None),  # beyond a patch centre's limit
        ((0.0, 0.0, 1.0), (float("nan"), 0.0, -1.0), None),
        ((0.0, float("inf"), 1.0), (0.0, 0.0, -1.0), None),
        (("a", 0.0, 1.0), (0.0, 0.0, -1.0), None),
    ],
)
def test_a_clicks_ray_meets_the_floor_within_limits(origin, direction, expected):
    assert floor_point(origin, direction) == expected
    assert MAX_PATCH_CENTRE_M < 1e9


def test_a_click_places_the_forms_patch_only_when_asked_for_and_live(tmp_path):
    registry = ViewRegistry()
    sent: list[ChangeFloor] = []

    def submit(command):
        sent.append(command)
        future = Future()
        future.set_result({"id": 7, "applies_at_s": 1.0, "pending": False})
        return future

    placer = ClickPlacer(registry, submit)
    down = ((2.0, -1.0, 2.0), (0.0, 0.0, -1.0))
    assert placer.click(KEY, None, *down) is None  # placing is off
    registry.set_placing(KEY, {"shape": "disc", "radius_m": 0.3, "friction": 0.05})
    command = placer.click(KEY, None, *down)
    assert command is not None and sent == [command]
    assert command.op == "add" and command.source == CLICK_SOURCE
    assert command.patch == Patch("disc", x_m=2.0, y_m=-1.0, radius_m=0.3, friction=0.05)
    assert placer.click(KEY, None, (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)) is None  # not the floor
    registry.set(ViewState(key=KEY, run_id="r", run_dir=tmp_path))  # the view shows another run
    assert placer.click(KEY, None, *down) is None
    registry.set(ViewState(key=KEY))
    registry.set_placing(KEY, None)
    assert placer.click(KEY, None, *down) is None
    assert len(sent) == 1


def test_placing_needs_a_valid_patch_and_a_server_without_a_token(app_client):
    client = app_client(autostart=False)
    r = client.put(f"/api/views/{KEY}/placing", json={"patch": {"shape": "rect", "friction": 50}})
    assert r.status_code == 422 and "friction" in r.json()["message"]
    r = client.put(
        f"/api/views/{KEY}/placing", json={"patch": {"shape": "disc", "radius_m": 0.2, "friction": 2}}
    )
    assert r.status_code == 200, r.text
    assert r.json()["placing"] and r.json()["allowed"] and r.json()["patch"]["radius_m"] == 0.2
    assert client.get(f"/api/views/{KEY}/placing").json()["patch"]["friction"] == 2
    assert client.put(f"/api/views/{KEY}/placing", json={"patch": None}).json()["placing"] is False
    assert client.put("/api/views/NOT-A-KEY/placing", json={"patch": None}).status_code == 422

    guarded = app_client(autostart=False, token="s3cret")
    headers = {"authorization": "Bearer s3cret"}
    body = {"patch": {"friction": 0.05}}
    for h in ({}, headers):  # viser has no login: not even the token lets clicks place patches
        r = guarded.put(f"/api/views/{KEY}/placing", json=body, headers=h)
        assert r.status_code == 403 and "no login" in r.json()["detail"]
    assert guarded.get(f"/api/views/{KEY}/placing").json() == {
        "key": KEY,
        "allowed": False,
        "placing": False,
        "patch": None,
    }
    assert guarded.app.state.server.worker.publisher.placer is None  # never listens for clicks
    assert client.app.state.server.worker.publisher.placer is not None


# ---------------------------------------------------------------------- a click over viser's websocket
def click_message(origin, direction) -> bytes:
    """A browser's click on the scene (viser 1.1's ScenePointerMessage, plain msgpack)."""
    import msgspec

    return msgspec.msgpack.encode(
        {
            "type": "ScenePointerMessage",
            "event_type": "click",
            "ray_origin": list(origin),
            "ray_direction": list(direction),
            "screen_pos": [[0.5, 0.5]],
            "modifier": None,
        }
    )


def clicking_browser(port, key, clicks_enabled: list):
    """A websocket client like a browser's viser view (camera report, then messages in a thread);
    ``clicks_enabled`` gets each ScenePointerEnableMessage sent to it."""
    import threading

    from websockets.sync.client import connect

    from snakecpg.server.tools.viewer_probe import VISER_SUBPROTOCOL, camera_message

    ws = connect(f"ws://127.0.0.1:{port}/view/{key}", subprotocols=[VISER_SUBPROTOCOL], max_size=None)
    ws.send(camera_message())
    stop = threading.Event()

    def receive():
        while not stop.is_set():
            try:
                payload = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:
                return
            for m in decode_viser_frame(payload):
                if m.get("type") == "ScenePointerEnableMessage":
                    clicks_enabled.append(m)

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()

    def close():
        stop.set()
        thread.join(5)
        ws.close()

    return ws, close


@pytest.mark.parametrize("token", [None, "s3cret"])
def test_a_click_in_the_3d_view_adds_the_patch_without_a_token_only(app_client, token):
    client = app_client(token=token)
    wait_for_status(client, lambda s: s["state"] == "running")
    key = KEY if token is None else KEY[::-1]
    enabled: list = []
    ws, close = clicking_browser(client.app.state.server.viser_port, key, enabled)
    try:
        wait_for(lambda: client.get(f"/api/views/{key}").json()["connected"])
        body = {
            "patch": {"shape": "rect", "size_x_m": 0.5, "size_y_m": 0.25, "angle_deg": 15, "friction": 0.2}
        }
        r = client.put(f"/api/views/{key}/placing", json=body)
        if token is None:
            assert r.status_code == 200
            wait_for(lambda: any(m["event_type"] == "click" and m["modifiers"] for m in enabled))
        else:
            assert r.status_code == 403
        ws.send(click_message((2.0, -1.0, 3.0), (0.0, 0.0, -1.0)))
        if token is None:
            st = wait_for_status(client, lambda s: len(s["floor"]) == 1)
            (patch,) = st["floor"]
            assert (patch["x_m"], patch["y_m"], patch["size_x_m"], patch["size_y_m"]) == (
                2.0,
                -1.0,
                0.5,
                0.25,
            )
            assert (patch["angle_deg"], patch["friction"]) == (15.0, 0.2)
            run_dir = client.runs_dir / st["run_id"]
            added = [e for e in read_events(run_dir) if e.get("event") == "floor_changed"]
            assert [(e["op"], e["source"]) for e in added] == [("add", CLICK_SOURCE)]
            # Placing off: the next click changes nothing.
            client.put(f"/api/views/{key}/placing", json={"patch": None})
            wait_for(lambda: any(not m["modifiers"] for m in enabled))
        ws.send(click_message((0.0, 0.0, 3.0), (0.0, 0.0, -1.0)))
        time.sleep(1.0)
        floor = client.get("/api/floor").json()["patches"]
        assert len(floor) == (1 if token is None else 0)
        if token is not None:
            assert enabled == []  # clicks were never even turned on in that view
    finally:
        close()
        client.post("/api/pause", headers={"authorization": f"Bearer {token}"} if token else {})
