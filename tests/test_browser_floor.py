"""The Floor card in a real browser: Debian's chromium driven by Playwright, against `snakecpg serve`.

Adds patches from the card's form (and a bad one, refused with the API's message), lists them with
their colour, deletes one and clears the rest; places one by clicking the floor in the 3D view; on a
server with a token the 3D view cannot place patches and the form needs the token; a watched run's
floor shows as it was at the time on show, read-only. Needs ``apt-get install -y chromium`` and
``pip install playwright`` (never ``playwright install``); fails, not skips, without them.
"""

import csv
import json
import math
import time

import pytest

from snakecpg.server.tools.served import (
    get_json,
    post,
    start_server,
    status,
    stop_server,
    wait_status,
    wait_until,
)
from snakecpg.sim.render import friction_rgb

pytestmark = pytest.mark.browser  # make test-slow (CI's second step)

TIMEOUT_MS = 45_000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    runs_dir = tmp_path_factory.mktemp("floor-browser-runs")
    proc, base = start_server(runs_dir)
    yield base, runs_dir
    stop_server(proc)


def open_dashboard(browser, base, problems):
    """A page showing the dashboard, its 3D view rendered; the page's console errors, uncaught
    exceptions and HTTP errors go to ``problems``."""
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    page.set_default_timeout(TIMEOUT_MS)
    page.on(
        "console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None
    )
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("response", lambda r: problems.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None)
    page.goto(base + "/")
    viser = page.frame_locator("#viser")
    viser.locator("canvas").first.wait_for(state="visible")
    page.wait_for_function("() => document.querySelectorAll('#floor-presets button').length === 4")
    return page, viser


def rgb(mu: float) -> str:
    """The CSS colour of friction ``mu`` in the trail's colour map."""
    r, g, b = (int(c) for c in friction_rgb(mu)[0])
    return f"rgb({r}, {g}, {b})"


def floor(base: str) -> list[dict]:
    return get_json(base, "/api/floor")["patches"]


def patch_items(page):
    return page.locator("#floor-list li.floor-patch")


def fill_form(page, **fields: object) -> None:
    if "shape" in fields:
        page.select_option("#floor-shape", str(fields.pop("shape")))
    for name, value in fields.items():
        page.fill(f"#floor-form [name={name}]", str(value))


def events(runs_dir, run_id) -> list[dict]:
    lines = (runs_dir / run_id / "events.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def test_the_floor_card_adds_lists_refuses_deletes_and_clears(browser, server):
    base, runs_dir = server
    wait_status(base, lambda s: s["state"] == "running")
    problems: list[str] = []
    page, _ = open_dashboard(browser, base, problems)
    assert page.locator("#floor-list").text_content().strip() == "uniform floor: no patches"

    # A rotated rectangle of ice from the form (the preset sets the friction).
    fill_form(page, shape="rect", x_m=1.5, y_m=-0.5, size_x_m=0.8, size_y_m=0.4, angle_deg=20)
    page.locator("#floor-presets button", has_text="ice").click()
    assert page.input_value("#floor-friction") == "0.05"
    page.click("#floor-add")
    page.wait_for_function(
        "() => document.getElementById('floor-msg').textContent.startsWith('patch 0 added')"
    )
    patch_items(page).first.wait_for()
    item = patch_items(page).first
    assert item.get_attribute("data-id") == "0"
    assert "rect at (1.5, -0.5) m, 0.8 × 0.4 m, 20°" in item.text_content()
    assert "μ 0.05" in item.text_content()
    assert item.locator(".swatch").evaluate("e => e.style.backgroundColor") == rgb(0.05)
    (patch,) = floor(base)
    assert patch == {
        "id": 0,
        "shape": "rect",
        "x_m": 1.5,
        "y_m": -0.5,
        "size_x_m": 0.8,
        "size_y_m": 0.4,
        "angle_deg": 20.0,
        "radius_m": 0.5,
        "friction": 0.05,
    }

    # A friction out of range: the API's 422 message shows in the card, and nothing is added.
    fill_form(page, friction=50)
    page.click("#floor-add")
    page.wait_for_function("() => document.getElementById('floor-msg').classList.contains('bad')")
    message = page.locator("#floor-msg").text_content()
    assert message.startswith("friction:") and "10" in message, message
    assert [p for p in problems if "/api/floor/patches" in p] == [f"HTTP 422: {base}/api/floor/patches"]
    assert len(floor(base)) == 1

    # A carpet disc: the form shows the radius for a disc, not the rectangle's fields.
    fill_form(page, shape="disc", x_m=-1, y_m=1)
    assert page.locator("#floor-form [name=radius_m]").is_visible()
    assert not page.locator("#floor-form [name=size_x_m]").is_visible()
    fill_form(page, radius_m=0.3)
    page.locator("#floor-presets button", has_text="carpet").click()
    page.click("#floor-add")
    page.wait_for_function("() => document.querySelectorAll('#floor-list li.floor-patch').length === 2")
    disc = patch_items(page).nth(1)
    assert "disc at (-1, 1) m, r 0.3 m" in disc.text_content() and "μ 2" in disc.text_content()
    assert disc.locator(".swatch").evaluate("e => e.style.backgroundColor") == rgb(2.0)
    assert page.locator("#floor-count").text_content() == "2 / 64"
    assert [(p["id"], p["shape"], p["friction"]) for p in floor(base)] == [
        (0, "rect", 0.05),
        (1, "disc", 2.0),
    ]

    # Delete the rectangle, then clear the floor.
    page.click("#floor-list li[data-id='0'] button.floor-del")
    page.wait_for_function("() => document.querySelectorAll('#floor-list li.floor-patch').length === 1")
    assert patch_items(page).first.get_attribute("data-id") == "1"
    assert [p["id"] for p in floor(base)] == [1]
    page.click("#floor-clear")
    page.wait_for_function(
        "() => document.getElementById('floor-list').textContent.trim() === 'uniform floor: no patches'"
    )
    assert floor(base) == []
    run_id = status(base)["run_id"]
    ops = [(e["op"], e["source"]) for e in events(runs_dir, run_id) if e["event"] == "floor_changed"]
    assert ops == [("add", "api"), ("add", "api"), ("remove", "api"), ("clear", "api")]
    assert [p for p in problems if "422" not in p] == [], problems
    page.close()


def test_a_click_on_the_floor_in_the_3d_view_places_the_forms_patch(browser, server):
    base, runs_dir = server
    wait_status(base, lambda s: s["state"] == "running")
    problems: list[str] = []
    page, _ = open_dashboard(browser, base, problems)
    key = page.evaluate("tl.key")
    wait_until(lambda: get_json(base, f"/api/views/{key}"), lambda v: v["connected"], 30.0)
    fill_form(page, shape="disc", radius_m=0.25)
    page.locator("#floor-presets button", has_text="wet tiles").click()
    assert page.is_enabled("#floor-click")
    page.check("#floor-click")
    placing = wait_until(lambda: get_json(base, f"/api/views/{key}/placing"), lambda v: v["placing"], 10.0)
    assert placing["patch"] == {
        "shape": "disc",
        "size_x_m": 1.0,
        "size_y_m": 1.0,
        "angle_deg": 0.0,
        "radius_m": 0.25,
        "friction": 0.2,
    }

    # The view follows the snake: its middle looks at the floor under the snake. (A mouse click at
    # the view's middle, as a person's: viser's canvases lie on top of one another.)
    box = page.locator("#viser").bounding_box()
    middle = (box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    before = len(floor(base))

    def placed():
        # (the view starts listening for clicks with its next tick; click until it does)
        if len(floor(base)) == before:
            page.mouse.click(*middle)
            time.sleep(0.5)
        return floor(base)[before:]

    (patch,) = wait_until(placed, lambda new: len(new) == 1, 20.0)
    assert (patch["shape"], patch["radius_m"], patch["friction"]) == ("disc", 0.25, 0.2)
    st = status(base)
    head = [e for e in events(runs_dir, st["run_id"]) if e["event"] == "floor_changed"][-1]
    assert head["source"] == "viewer click" and head["id"] == patch["id"]
    # On the snake's path: the view's middle looks at the floor under the snake it follows (which
    # moved on by about a metre a second meanwhile).
    with (runs_dir / st["run_id"] / "metrics.csv").open() as f:
        path = [(float(r["head_x_m"]), float(r["head_y_m"])) for r in csv.DictReader(f)]
    nearest = min(math.dist(xy, (patch["x_m"], patch["y_m"])) for xy in path)
    assert nearest < 0.5, (nearest, patch)
    page.wait_for_function(f"() => !!document.querySelector('#floor-list li[data-id=\"{patch['id']}\"]')")

    # Placing off: clicks change nothing.
    page.uncheck("#floor-click")
    wait_until(lambda: get_json(base, f"/api/views/{key}/placing"), lambda v: not v["placing"], 10.0)
    time.sleep(0.3)
    page.mouse.click(*middle)
    time.sleep(1.5)
    assert len(floor(base)) == before + 1
    assert problems == [], problems
    page.close()


def test_with_a_token_the_3d_view_cannot_place_and_the_form_needs_the_token(browser, serve, tmp_path):
    proc, base = serve(tmp_path / "token-runs", "--token", "floor-s3cret")
    wait_status(base, lambda s: s["state"] == "running")
    problems: list[str] = []
    page, _ = open_dashboard(browser, base, problems)
    page.wait_for_function("() => document.getElementById('floor-click').disabled")
    assert "no login" in page.locator("#floor-click-note").text_content()
    key = page.evaluate("tl.key")
    answer = page.evaluate(
        "([key]) => fetch(`/api/views/${key}/placing`, {method: 'PUT', "
        "headers: {'Content-Type': 'application/json'}, body: JSON.stringify({patch: {friction: 0.05}})})"
        ".then(r => r.status)",
        [key],
    )
    assert answer == 403

    # The form asks for the token, then works with it.
    fill_form(page, shape="rect", x_m=2, y_m=0)
    page.click("#floor-add")
    page.wait_for_selector("#token-dialog[open]")
    page.fill("#token-input", "floor-s3cret")
    page.click("#token-ok")
    page.click("#floor-add")
    patch_items(page).first.wait_for()
    assert [p["x_m"] for p in floor(base)] == [2.0]
    assert page.is_disabled("#floor-click")
    assert [p for p in problems if "401" not in p and "403" not in p] == [], problems
    page.close()


def test_a_watched_runs_floor_shows_as_it_was_read_only(browser, serve, tmp_path):
    runs_dir = tmp_path / "timeline-runs"
    proc, base = serve(runs_dir, "--duration-s", "20", "--floor-patches", "rect x=5 y=0 w=1 h=1 mu=0.05")
    wait_status(base, lambda s: s["state"] == "running" and s["sim_time_s"] > 1.0)
    post(
        base,
        "/api/floor/patches",
        {"shape": "disc", "x_m": -3.0, "y_m": 0.0, "radius_m": 0.5, "friction": 2.0},
    )
    post(base, "/api/speed", {"factor": "max"})
    finished = wait_status(base, lambda s: s["state"] == "finished", 120)["run_id"]
    (added,) = [e for e in events(runs_dir, finished) if e["event"] == "floor_changed"]
    post(base, "/api/speed", {"factor": 1})
    post(base, "/api/runs", {"duration_s": 3000})  # a live run trains beside the one watched
    problems: list[str] = []
    page, _ = open_dashboard(browser, base, problems)
    page.wait_for_function("() => document.getElementById('floor-source').textContent.includes('live')")

    page.locator(f'#runs-table tr[data-run="{finished}"] button.watch').click()
    page.wait_for_function("() => !tl.live && tl.tEnd === 20")
    before = round(added["t_s"] / 2, 1)
    page.locator("#tl-slider").fill(str(before))
    page.wait_for_function(
        f"() => document.getElementById('floor-source').textContent.includes('t = {before}')"
    )
    assert [i.get_attribute("data-id") for i in patch_items(page).all()] == ["0"]
    assert page.is_disabled("#floor-add") and page.locator("button.floor-del").count() == 0
    assert "read-only" in page.locator("#floor-source").text_content()
    page.locator("#tl-slider").fill("15")
    page.wait_for_function("() => document.querySelectorAll('#floor-list li.floor-patch').length === 2")
    assert "disc at (-3, 0) m" in patch_items(page).nth(1).text_content()

    # Live again: the live run's floor (the config's rectangle), editable.
    page.click("#tl-live")
    page.wait_for_function("() => !document.getElementById('floor-edit').disabled")
    page.wait_for_function("() => document.querySelectorAll('#floor-list li.floor-patch').length === 1")
    assert page.locator("button.floor-del").count() == 1
    assert problems == [], problems
    page.close()
