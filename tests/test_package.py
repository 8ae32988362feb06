"""The project as a built package: the wheel holds the dashboard page, and the page is served from an
installed copy (not from the source tree, which only an editable install would have).

Slow (make test-slow): pip builds the wheel from a copy of the tree and a fresh interpreter imports it.
The fast set serves the page from the source tree (test_server_api)."""

import shutil
import subprocess
import sys
import textwrap
import zipfile

import pytest

pytestmark = pytest.mark.slow

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent
PAGE_FILES = (
    "index.html",
    "app.js",
    "curves.js",
    "style.css",
    "favicon.svg",
    "vendor/uPlot.iife.min.js",
    "vendor/uPlot.min.css",
)


def test_the_wheel_holds_the_page_and_an_installed_copy_serves_it(tmp_path):
    # Built from a copy: setuptools writes build/ and *.egg-info next to the sources.
    source = tmp_path / "src"
    skip = shutil.ignore_patterns(".*", "build", "*.egg-info", "runs", "test-output", "__pycache__")
    shutil.copytree(ROOT, source, ignore=skip)
    dist = tmp_path / "dist"
    out = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), str(source)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    (wheel,) = (tmp_path / "dist").glob("snakecpg-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path / "site")
    assert {f"web/{name}" for name in PAGE_FILES} <= names, sorted(n for n in names if n.startswith("web/"))
    sources = {
        p.relative_to(ROOT).as_posix()
        for d in ("sim", "learning", "server")
        for p in (ROOT / d).rglob("*.py")
    }
    assert sources <= names, sorted(sources - names)  # every module, subpackages too

    # The unpacked wheel first on the path, run from elsewhere: the page comes from the installed copy.
    script = textwrap.dedent(
        f"""
        from pathlib import Path
        import server.app, web
        site = Path({str(tmp_path / "site")!r})
        assert Path(web.__file__).parent == site / "web", web.__file__
        assert server.app.WEB_DIR == site / "web", server.app.WEB_DIR
        from fastapi.testclient import TestClient
        from server.app import Settings, create_app
        app = create_app(Settings(runs_dir=Path("runs"), viser_port=0, autostart=False, plots=False))
        with TestClient(app, base_url="http://127.0.0.1") as client:
            for path in ("/", *("/" + name for name in {PAGE_FILES!r})):
                r = client.get(path)
                assert r.status_code == 200 and r.content, (path, r.status_code)
            assert "<iframe" in client.get("/").text
        print("served")
        """
    )
    run = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0 and "served" in run.stdout, run.stdout + run.stderr
