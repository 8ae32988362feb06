"""The dashboard in a real browser: Debian's chromium driven by Playwright, against `snakecpg serve`.

Needs ``apt-get install -y chromium`` and ``pip install playwright`` (never ``playwright install``:
the system chromium is used). Without them this test fails and says so; it does not skip.
Leaves a screenshot in test-output/dashboard.png.
"""

import io
import json
import re
from pathlib import Path

import httpx
import imageio.v3 as iio
import numpy as np
import pytest

from snakecpg.learning.studies.tables import best_w3_at
from snakecpg.server.tools.served import post, start_server, status, stop_server, wait_status

pytestmark = pytest.mark.browser  # make test-slow (CI's second step)

OUT = Path(__file__).resolve().parent.parent / "test-output"
TIMEOUT_MS = 45_000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    runs_dir = tmp_path_factory.mktemp("browser-runs")
    proc, base = start_server(runs_dir)
    yield base, runs_dir
    stop_server(proc)


def open_dashboard(browser, base, problems=None):
    """A page showing the dashboard, its 3D view rendered. Console errors, uncaught exceptions and
    failed requests of the page go to ``problems``."""
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(TIMEOUT_MS)
    if problems is not None:
        page.on(
            "console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None
        )
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
        page.on(
            "response", lambda r: problems.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None
        )
    page.goto(base + "/")
    viser = page.frame_locator("#viser")
    viser.locator("canvas").first.wait_for(state="visible")
    return page, viser


def wait_or_explain(page, expression: str, explain) -> None:
    """``page.wait_for_function(expression)``; on a timeout the failure says what ``explain()`` returns
    (the page's and the server's state), so a rare failure in CI can be read from its log."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        page.wait_for_function(expression)
    except PlaywrightTimeout:
        raise AssertionError(f"{expression} did not hold within {TIMEOUT_MS} ms: {explain()}") from None


TIMELINE_STATE_JS = (
    "JSON.stringify({t: tl.t, playing: tl.playing, rate: tl.rate, live: tl.live, runId: tl.runId,"
    " tEnd: tl.tEnd, runIsLive: tl.runIsLive, sending: tl.sending, queued: tl.queued, wish: tl.wish,"
    " info: document.getElementById('tl-info').textContent})"
)


def text(page, selector) -> str:
    return page.locator(selector).text_content() or ""


def sim_time_on_page(page) -> float:
    match = re.match(r"\s*([0-9.]+)", text(page, "#st-sim"))
    return float(match.group(1)) if match else -1.0


def test_dashboard_renders_and_friction_set_on_the_page_reaches_the_run(browser, server):
    base, runs_dir = server
    wait_status(base, lambda s: s["state"] == "running")
    post(base, "/api/speed", {"factor": 10})
    problems: list[str] = []
    page, viser = open_dashboard(browser, base, problems)

    # The 3D view renders into a real, sized canvas; its panel holds only this browser's view options.
    box = viser.locator("canvas").first.bounding_box()
    assert box is not None and box["width"] > 900 and box["height"] > 400
    # The panel starts collapsed to its title bar (viser's connection status), so it covers almost
    # none of the view, in the top-right corner, clear of the notices viser shows top left (a GPU-less
    # browser's "Software WebGL rendering detected" stays until closed); a click on its title opens it.
    panel = viser.locator(".mantine-Paper-root", has_text="Connected").first
    panel.wait_for()
    small = panel.bounding_box()
    assert small is not None and small["height"] < 60
    assert small["width"] * small["height"] < 0.03 * box["width"] * box["height"]
    assert viser.get_by_text("Follow the snake").count() == 0
    assert small["x"] > box["x"] + box["width"] / 2
    viser.get_by_text("Connected").first.click()
    viser.get_by_text("Follow the snake").first.wait_for()
    run_id = status(base)["run_id"]
    for elsewhere in (run_id, "Friction", "Weights", "Pause"):
        assert viser.get_by_text(elsewhere).count() == 0, f"{elsewhere!r} is in the viser panel too"

    # The page's status advances.
    page.wait_for_function("() => /^[0-9]/.test(document.getElementById('st-sim').textContent)")
    first = sim_time_on_page(page)
    page.wait_for_function(f"() => parseFloat(document.getElementById('st-sim').textContent) > {first + 1.0}")
    assert text(page, "#st-state") == "running" and text(page, "#st-run") == run_id

    # The page's curves fill in: the weights plot gets the run's history, the CPG plot every segment.
    page.wait_for_function("() => state.plots.weights.data[0].length > 10")
    page.click("#curve-tabs button[data-tab='cpg']")
    page.wait_for_function("() => state.plots.mn.data[1].length === 100")
    assert page.locator("[data-panel='cpg'] canvas").first.is_visible()
    page.wait_for_function("() => state.plots.torque.data[1].length === 9")  # one torque per joint
    assert text(page, "#torque-note") == "(ideal motors: no limit)"  # the default plant
    page.click("#curve-tabs button[data-tab='weights']")

    # The friction limit comes from the server, not the page.
    info_max = json.loads(page.evaluate("fetch('/api/info').then(r => r.text())"))["max_friction"]
    assert text(page, "#friction-range") == f"0 < μ ≤ {info_max:g}"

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
    assert f"t = {applies_at:.1f} s" in text(page, "#friction-msg")

    # The friction box shows the run's friction: after a preset, and after a change made elsewhere.
    page.click(".preset[data-mu='1.0']")
    page.wait_for_function("() => document.getElementById('st-friction').textContent === '1'")
    assert page.input_value("#friction-value") == "1"
    post(base, "/api/friction", {"value": 0.35})
    page.wait_for_function("() => document.getElementById('friction-value').value === '0.35'")

    # The Weights plot draws the best w3 for the run's friction now (the shipped table's, dotted).
    best = 1e3 * float(best_w3_at([0.35], "ideal")[0])  # the default plant's table
    page.wait_for_function(
        "(b) => { const d = state.plots.weights.data; const n = d[0].length - 1;"
        " return d[4][n] === 0.35 && Math.abs(d[5][n] - b) < 0.2; }",
        arg=best,
    )

    # The runs table offers the logs; the server counts this browser.
    page.locator(f"#runs-table a[href='/api/runs/{run_id}/metrics.csv']").wait_for()
    assert status(base)["viewers"] >= 1

    page.wait_for_timeout(1000)  # let the trail and the curves grow before the picture
    OUT.mkdir(exist_ok=True)
    page.screenshot(path=str(OUT / "dashboard.png"))

    # A bad value is refused on the page and changes nothing.
    page.fill("#friction-value", "11")
    page.click("#friction-apply")
    page.wait_for_function("() => document.getElementById('friction-msg').className.includes('bad')")
    assert status(base)["friction"] == 0.35

    # A new run with the paper's learner, chosen in the New run form.
    page.click("#new-run summary")
    page.fill("#new-run-form input[name='seed']", "5")
    page.select_option("#new-run-form select[name='drive_rule']", "paper")
    page.click("#new-run-form button[type='submit']")
    page.wait_for_function("() => document.getElementById('new-run-msg').textContent.startsWith('started')")
    new_id = text(page, "#new-run-msg").split()[-1]
    wait_status(base, lambda s: s["run_id"] == new_id)
    config = json.loads((runs_dir / new_id / "config.json").read_text())["config"]
    assert config["seed"] == 5 and config["learner"]["drive_rule"] == "paper"

    # The paper's learner as written, a preset of the same form; its options are the presets.
    from snakecpg.learning.config.presets import PRESETS

    options = page.eval_on_selector_all(
        "#new-run-form select[name='preset'] option", "os => os.map(o => o.value)"
    )
    assert sorted(options) == sorted(["", *PRESETS])
    page.select_option("#new-run-form select[name='drive_rule']", "")
    page.select_option("#new-run-form select[name='preset']", "paper-exact")
    page.click("#new-run-form button[type='submit']")
    page.wait_for_function(
        f"() => {{ const t = document.getElementById('new-run-msg').textContent;"
        f" return t.startsWith('started') && !t.endsWith('{new_id}'); }}"
    )
    exact_id = text(page, "#new-run-msg").split()[-1]
    wait_status(base, lambda s: s["run_id"] == exact_id)
    config = json.loads((runs_dir / exact_id / "config.json").read_text())["config"]
    assert config["learner"]["drive_band"] is False and config["learner"]["s1_average_steps"] == 1
    assert problems == [], problems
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

    # ...and coming back it sees the change at once.
    page, viser = open_dashboard(browser, base)
    page.wait_for_function("() => document.getElementById('st-state').textContent === 'paused'")
    assert text(page, "#st-friction") == "0.7" and page.input_value("#friction-value") == "0.7"
    assert text(page, "#pause-btn") == "Resume" and text(page, "#st-run") == run_id

    # A second browser (its own context: no shared cache or storage) joins late and sees the same.
    other = browser.new_context(viewport={"width": 1200, "height": 800})
    late = other.new_page()
    late.set_default_timeout(TIMEOUT_MS)
    late.goto(base + "/")
    late.frame_locator("#viser").locator("canvas").first.wait_for(state="visible")
    late.wait_for_function("() => document.getElementById('st-state').textContent === 'paused'")
    assert text(late, "#st-run") == run_id
    wait_status(base, lambda s: s["viewers"] >= 2)

    # A change made in one browser shows in the other.
    page.click("#pause-btn")  # Resume
    late.wait_for_function("() => document.getElementById('st-state').textContent === 'running'")
    late.click(".preset[data-mu='0.1']")
    wait_status(base, lambda s: s["friction"] == 0.1)
    page.wait_for_function("() => document.getElementById('st-friction').textContent === '0.1'")
    late.click("#speed-group button[data-speed='max']")
    page.wait_for_function("() => document.getElementById('st-speed').textContent === 'max'")
    assert status(base)["speed"] == "max"
    other.close()
    page.close()


def test_a_finished_run_opens_in_the_timeline_and_scrubs_in_this_browser_only(browser, serve, tmp_path):
    """Watch a finished run, move the slider to a time, read back the time and the pose shown; the
    pose is the logged one (metrics.csv's head position at that step, within 1 mm); the curves show
    that run with a cursor at that time; a second browser stays on the live run."""
    import csv

    from snakecpg.server.tools.served import get_json, wait_until

    runs_dir = tmp_path / "timeline-runs"
    proc, base = serve(runs_dir, "--duration-s", "30", "--friction-schedule", "0:1.0,15:0.1")
    wait_status(base, lambda s: s["state"] == "running")
    post(base, "/api/speed", {"factor": "max"})
    finished = wait_status(base, lambda s: s["state"] == "finished", 120)["run_id"]
    post(base, "/api/speed", {"factor": 1})
    post(base, "/api/runs", {"duration_s": 3000})  # a live run trains beside the one watched
    problems: list[str] = []
    page, viser = open_dashboard(browser, base, problems)
    other, _ = open_dashboard(browser, base)

    page.locator(f'#runs-table tr[data-run="{finished}"] button.watch').click()
    page.wait_for_function("() => !tl.live && tl.tEnd === 30")
    assert page.locator(".tl-mark-friction").count() == 1  # the change at 15 s, marked
    page.locator("#tl-slider").fill("21.7")
    page.wait_for_function("() => document.getElementById('tl-info').dataset.t === '21.7'")
    assert text(page, "#tl-time").startswith("21.7 / 30.0 s")
    assert "μ = 0.1" in text(page, "#tl-info")
    head = (
        float(page.locator("#tl-info").get_attribute("data-head-x")),
        float(page.locator("#tl-info").get_attribute("data-head-y")),
    )
    rows = list(csv.DictReader((runs_dir / finished / "metrics.csv").open()))
    row = min(rows, key=lambda r: abs(float(r["t_s"]) - 21.7))
    assert abs(head[0] - float(row["head_x_m"])) < 1e-3 and abs(head[1] - float(row["head_y_m"])) < 1e-3
    # The curves are the watched run's (30 s long), with the cursor at the time on show.
    page.wait_for_function("() => state.curvesRun !== null && state.plots.weights.data[0].at(-1) === 30")
    assert page.locator('[data-plot="plot-weights"]').get_attribute("data-cursor-t") == "21.7"

    # The server drew it into this browser's own view; the other browser's view stays live.
    key = page.evaluate("tl.key")
    view = wait_until(lambda: get_json(base, f"/api/views/{key}"), lambda v: v["connected"], 30.0)
    assert not view["live"] and view["run_id"] == finished and view["t_s"] == 21.7
    # (viser counts a browser connected from its first camera report, which a second tab may send late)
    other_key = other.evaluate("tl.key")
    other_view = wait_until(lambda: get_json(base, f"/api/views/{other_key}"), lambda v: v["connected"], 30.0)
    assert other_view["live"]
    assert text(other, "#tl-time").startswith("live")

    # Play at x10 moves the time on; Live goes back.
    def explain():
        return {
            "page": page.evaluate(TIMELINE_STATE_JS),
            "server's view": get_json(base, f"/api/views/{key}"),
            "problems": problems,
        }

    page.click("#tl-rate button[data-rate='10']")
    page.click("#tl-play")
    wait_or_explain(page, "() => tl.t > 24", explain)
    page.click("#tl-live")
    wait_or_explain(page, "() => document.getElementById('tl-time').textContent.startsWith('live')", explain)
    # (the page shows Live at once; its PUT may wait for one in flight, so the server is asked until then)
    wait_until(lambda: get_json(base, f"/api/views/{key}"), lambda v: v["live"], 10.0)
    page.wait_for_timeout(1000)  # an answer to an older wish (a play poll) must not undo Live
    assert text(page, "#tl-time").startswith("live")
    assert get_json(base, f"/api/views/{key}")["live"]
    OUT.mkdir(exist_ok=True)
    page.screenshot(path=str(OUT / "timeline.png"))
    assert problems == [], problems
    page.close()
    other.close()


def test_the_compare_view_shows_two_finished_runs_and_their_mean(browser, serve, tmp_path):
    """An experiment of two seeds (one grid cell) run into the runs folder: the Experiments view lists
    it finished, its report shows 2/2 done, and Compare draws both runs and their mean, which is the
    mean of the two curves the page drew."""
    from snakecpg.learning.experiments.running import run_experiment
    from snakecpg.learning.experiments.spec import parse_experiment

    runs_dir = tmp_path / "compare-runs"
    experiment = parse_experiment({"name": "two-seeds", "base": {"duration_s": 6}, "grid": {"seed": [0, 1]}})
    run_experiment(experiment, runs_dir / "experiments" / "two-seeds", jobs=1)
    _, base = serve(runs_dir, "--no-autostart")
    problems: list[str] = []
    page, _ = open_dashboard(browser, base, problems)

    page.locator('#exp-table tr[data-experiment="two-seeds"] button.open').click()
    page.wait_for_function("() => !document.getElementById('exp-detail').hidden")
    assert "2 of 2 runs done" in text(page, "#exp-detail-h")
    page.click("#exp-compare")
    page.wait_for_function("() => document.getElementById('plot-compare').dataset.runs === '2'")
    assert page.locator("#plot-compare").get_attribute("data-groups") == "1"
    # The heading error (the weights are still 0 in 6 s: the actor's warm-up).
    page.click("#cmp-columns button[data-col='s1_deg']")
    page.wait_for_function("() => document.getElementById('plot-compare').dataset.column === 's1_deg'")
    # series: t, run 0, run 1, mean, hi, lo; the mean the page draws is the mean of the two runs.
    data = page.evaluate("cmp.plot.data.map((s) => Array.from(s))")
    assert len(data) == 6 and len(data[0]) > 10
    for a, b, mean in zip(data[1], data[2], data[3], strict=True):
        assert mean == pytest.approx((a + b) / 2, abs=1e-3 * max(1.0, abs(a) + abs(b)))
    assert any(abs(a - b) > 1e-6 for a, b in zip(data[1], data[2], strict=True))  # two different runs
    OUT.mkdir(exist_ok=True)
    page.locator("#compare").screenshot(path=str(OUT / "compare.png"))
    assert problems == [], problems
    page.close()


def test_the_cpg_tab_shows_each_joints_torque_against_its_motors_limits(browser, serve, tmp_path):
    """On the faithful plant (DC gear motors) the torque plot draws, per joint, the torque and the
    most and least its motor can give at the joint's speed, the torque between them."""
    _, base = serve(tmp_path / "runs", "--config", "configs/faithful-plant.toml")
    wait_status(base, lambda s: s["state"] == "running" and s["sim_time_s"] > 1.0)
    page, _ = open_dashboard(browser, base)
    page.click("#curve-tabs button[data-tab='cpg']")
    page.wait_for_function("() => state.plots.torque.data[2].filter((v) => v != null).length === 9")
    torque, high, low = page.evaluate("[1, 2, 3].map((k) => state.plots.torque.data[k])")
    assert all(lo < t < hi for t, hi, lo in zip(torque, high, low, strict=True))
    assert text(page, "#torque-note") == ""
    assert page.locator("#plot-torque canvas").first.is_visible()
    page.close()


def test_a_film_made_from_the_page_downloads_as_an_mp4_and_a_ghost_is_drawn_in_the_view(
    browser, serve, tmp_path
):
    """The page's Film form and Ghost select (issue 34, items 2 and 4): a film made from the page end
    to end (the job, its progress, the download read back as an mp4), and a second run's snake drawn
    in this browser's 3D view."""
    from snakecpg.server.tools.served import get_json, wait_until

    runs_dir = tmp_path / "film-runs"
    proc, base = serve(runs_dir, "--duration-s", "10")
    wait_status(base, lambda s: s["state"] == "running")
    post(base, "/api/speed", {"factor": "max"})
    finished = wait_status(base, lambda s: s["state"] == "finished", 120)["run_id"]
    post(base, "/api/speed", {"factor": 1})
    post(base, "/api/runs", {"duration_s": 3000})  # a live run trains beside
    problems: list[str] = []
    page, viser = open_dashboard(browser, base, problems)

    # The row's Film button picks the run in the Film form; 2 s at 10 fps, 320 x 240.
    page.locator(f'#runs-table tr[data-run="{finished}"] button.film').click()
    assert page.input_value("#film-run") == finished
    form = page.locator("#film-form")
    form.locator("input[name='from_s']").fill("2")
    form.locator("input[name='to_s']").fill("4")
    form.locator("input[name='fps']").fill("10")
    form.locator("select[name='size']").select_option("320x240")
    page.click("#film-start")
    page.wait_for_function("() => !document.getElementById('film-link').hidden", timeout=120_000)
    assert text(page, "#film-msg").startswith(f"film of {finished} made: 21 frames")
    href = page.locator("#film-link").get_attribute("href")
    assert href == f"/api/runs/{finished}/film.mp4"
    got = httpx.get(base + href, timeout=30)
    assert got.status_code == 200 and got.headers["content-type"] == "video/mp4"
    frames = iio.imread(got.content, extension=".mp4")
    assert frames.shape == (21, 240, 320, 3)  # 2 s at 10 frames per sim second, both ends included
    job = get_json(base, f"/api/runs/{finished}/film")
    assert job["state"] == "finished" and job["frames_done"] == job["frames"] == 21
    assert not (runs_dir / finished / "film.part.mp4").exists()

    # The ghost: the watched run (held at 5 s) as its own ghost lies on the snake, pale blue and
    # see-through: the view's pixels change where the snake is, bluer, and nowhere else much.
    page.locator(f'#runs-table tr[data-run="{finished}"] button.watch').click()
    page.wait_for_function("() => !tl.live && tl.tEnd === 10")
    page.locator("#tl-slider").fill("5")
    page.wait_for_function("() => document.getElementById('tl-info').dataset.t === '5'")
    page.wait_for_timeout(1500)  # the scrubbed pose reaches the view
    before = _pixels(page)
    page.select_option("#ghost-run", finished)
    key = page.evaluate("tl.key")
    ghost = wait_until(
        lambda: get_json(base, f"/api/views/{key}/ghost"), lambda g: g["drawn_t_s"] == 5.0, 30.0
    )
    assert ghost["run_id"] == finished and ghost["frames"] >= 1
    page.wait_for_timeout(1500)  # the ghost's nodes reach the view
    after = _pixels(page)
    diff = after - before
    changed = np.abs(diff).max(axis=-1) > 25
    assert 0.0005 < changed.mean() < 0.2, changed.mean()  # the snake's pixels, not the whole view
    assert diff[changed][:, 2].mean() > diff[changed][:, 0].mean()  # bluer there
    assert "see-through" in text(page, "#ghost-info")
    assert not problems, problems
    page.close()


def _pixels(page) -> np.ndarray:
    from PIL import Image

    png = page.locator("#viser").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
