"""The dashboard in a real browser: Debian's chromium driven by Playwright, against `snakecpg serve`.

Needs ``apt-get install -y chromium`` and ``pip install playwright`` (never ``playwright install``:
the system chromium is used). Without them this test fails and says so; it does not skip.
Leaves a screenshot in test-output/dashboard.png.
"""

import json
import os
import re
import time
from pathlib import Path

import pytest
from test_server_process import post, start, status, stop, wait_status

from server.bench import CHROMIUM, CHROMIUM_ARGS

OUT = Path(__file__).resolve().parent.parent / "test-output"
TIMEOUT_MS = 45_000


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} not found: install it with 'apt-get update && apt-get install -y chromium'")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(
            "Playwright for Python is missing: '.venv/bin/pip install playwright' (not 'playwright install')"
        )
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    runs_dir = tmp_path_factory.mktemp("browser-runs")
    proc, base = start(runs_dir)
    yield base, runs_dir
    stop(proc)


def open_dashboard(browser, base):
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(base + "/")
    viser = page.frame_locator("#viser")
    viser.locator("canvas").first.wait_for(state="visible")
    return page, viser


def sim_time_on_page(page) -> float:
    text = page.locator("#st-sim").text_content() or ""
    match = re.match(r"\s*([0-9.]+)", text)
    return float(match.group(1)) if match else -1.0


def test_dashboard_renders_and_friction_set_on_the_page_reaches_the_run(browser, server):
    base, runs_dir = server
    wait_status(base, lambda s: s["state"] == "running")
    post(base, "/api/speed", {"factor": 10})
    page, viser = open_dashboard(browser, base)

    # The viser view renders into a real, sized canvas.
    box = viser.locator("canvas").first.bounding_box()
    assert box is not None and box["width"] > 200 and box["height"] > 200
    run_id = status(base)["run_id"]
    viser.get_by_text(run_id).first.wait_for()  # the viser status panel shows the live run

    # The page's status advances.
    page.wait_for_function("() => /^[0-9]/.test(document.getElementById('st-sim').textContent)")
    first = sim_time_on_page(page)
    page.wait_for_function(f"() => parseFloat(document.getElementById('st-sim').textContent) > {first + 1.0}")
    assert page.locator("#st-state").text_content() == "running"
    assert page.locator("#st-run").text_content() == run_id

    # Friction 0.1 through the page's own form.
    page.fill("#friction-value", "0.1")
    page.click("#friction-apply")
    page.wait_for_function("() => document.getElementById('friction-msg').textContent.includes('from t =')")
    page.wait_for_function("() => document.getElementById('st-friction').textContent === '0.1'")
    st = status(base)
    assert st["friction"] == 0.1 and st["last_friction_change"]["source"] == "api"
    applies_at = st["last_friction_change"]["applies_at_s"]
    events = [json.loads(line) for line in (runs_dir / run_id / "events.jsonl").read_text().splitlines()]
    changes = [e for e in events if e["event"] == "friction_changed"]
    assert changes[-1]["friction"] == 0.1 and changes[-1]["t_s"] == applies_at
    message = page.locator("#friction-msg").text_content()
    assert f"t = {applies_at:.1f} s" in message

    # The viser panel follows too, and the runs table offers the logs.
    viser.get_by_text(re.compile(r"μ = 0\.1")).first.wait_for()
    page.locator(f"#runs-table a[href='/api/runs/{run_id}/metrics.csv']").wait_for()
    assert status(base)["viewers"] >= 1

    time.sleep(1.0)  # let the curves and the trail fill in before the picture
    OUT.mkdir(exist_ok=True)
    page.screenshot(path=str(OUT / "dashboard.png"))

    # A bad value is refused on the page and changes nothing.
    page.fill("#friction-value", "11")
    page.click("#friction-apply")
    page.wait_for_function("() => document.getElementById('friction-msg').className.includes('bad')")
    assert status(base)["friction"] == 0.1
    page.close()


def test_reconnecting_and_late_browsers_see_the_current_state(browser, server):
    base, _ = server
    wait_status(base, lambda s: s["state"] == "running")
    page, viser = open_dashboard(browser, base)
    run_id = status(base)["run_id"]
    page.close()  # the browser goes away...

    # ...while it is away the run changes...
    post(base, "/api/friction", {"value": 0.7})
    post(base, "/api/pause", {})

    # ...and coming back it sees the change at once, on the page and in the viser view.
    page, viser = open_dashboard(browser, base)
    page.wait_for_function("() => document.getElementById('st-state').textContent === 'paused'")
    assert page.locator("#st-friction").text_content() == "0.7"
    assert page.locator("#pause-btn").text_content() == "Resume"
    viser.get_by_text(run_id).first.wait_for()
    viser.get_by_text("PAUSED").first.wait_for()
    viser.get_by_text(re.compile(r"μ = 0\.7")).first.wait_for()

    # A second browser (its own context: no shared cache or storage) joins late and sees the same.
    other = browser.new_context(viewport={"width": 1200, "height": 800})
    late = other.new_page()
    late.set_default_timeout(TIMEOUT_MS)
    late.goto(base + "/")
    late_viser = late.frame_locator("#viser")
    late_viser.locator("canvas").first.wait_for(state="visible")
    late_viser.get_by_text(run_id).first.wait_for()
    late.wait_for_function("() => document.getElementById('st-state').textContent === 'paused'")
    assert late.locator("#st-run").text_content() == run_id
    wait_status(base, lambda s: s["viewers"] >= 2)

    # A change made in one browser shows in the other.
    page.click("#pause-btn")  # Resume
    late.wait_for_function("() => document.getElementById('st-state').textContent === 'running'")
    late_viser.get_by_text("RUNNING").first.wait_for()

    # The viser view's own controls work too (they queue the same commands).
    late_viser.get_by_role("button", name="μ = 0.1").click()
    wait_status(base, lambda s: s["friction"] == 0.1 and s["last_friction_change"]["source"] == "viser")
    page.wait_for_function("() => document.getElementById('st-friction').textContent === '0.1'")
    late.click("#speed-group button[data-speed='max']")
    page.wait_for_function("() => document.getElementById('st-speed').textContent === 'max'")
    assert status(base)["speed"] == "max"
    other.close()
    page.close()
