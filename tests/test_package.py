"""The project as a built package: the wheel claims one top-level name, ``snakecpg``, holds every module
and the dashboard page under it, and an installed copy serves the page (not the source tree, which only
an editable install would have).

The wheel test is slow (make test-slow): pip builds the wheel from a copy of the tree and a fresh
interpreter imports it.
The fast set serves the page from the source tree (test_server_api)."""

import shutil
import subprocess
import sys
import textwrap
import tomllib
import zipfile

import pytest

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


@pytest.mark.slow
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
    page = {f"snakecpg/web/{name}" for name in PAGE_FILES}
    assert page <= names, sorted(n for n in names if "/web/" in n)
    sources = {
        "snakecpg/" + p.relative_to(ROOT).as_posix()
        for d in ("sim", "learning", "server")
        for p in (ROOT / d).rglob("*.py")
    }
    assert sources <= names, sorted(sources - names)  # every module, subpackages too
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"snakecpg"}, top  # no other top-level name (sim, learning, server, web)

    # The unpacked wheel first on the path, run from elsewhere: the page comes from the installed copy.
    script = textwrap.dedent(
        f"""
        from pathlib import Path
        import sys
        import snakecpg.server.app, snakecpg.web
        site = Path({str(tmp_path / "site")!r})
        assert Path(snakecpg.web.__file__).parent == site / "snakecpg" / "web", snakecpg.web.__file__
        assert snakecpg.server.app.WEB_DIR == site / "snakecpg" / "web", snakecpg.server.app.WEB_DIR
        assert snakecpg.__path__ == [str(site / "snakecpg")], snakecpg.__path__  # not a checkout
        from fastapi.testclient import TestClient
        from snakecpg.server.app import Settings, create_app
        app = create_app(Settings(runs_dir=Path("runs"), viser_port=0, autostart=False, plots=False))
        with TestClient(app, base_url="http://127.0.0.1") as client:
            for path in ("/", *("/" + name for name in {PAGE_FILES!r})):
                r = client.get(path)
                assert r.status_code == 200 and r.content, (path, r.status_code)
            assert "<iframe" in client.get("/").text
        claimed = {{"sim", "learning", "server", "web"}} & set(sys.modules)
        assert not claimed, claimed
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


def test_the_package_list_names_every_package_folder():
    # The wheel holds only the packages pyproject lists (a mapped layout cannot be found automatically).
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {"snakecpg"} | {
        "snakecpg." + ".".join(init.parent.relative_to(ROOT).parts)
        for d in ("sim", "learning", "server", "web")
        for init in (ROOT / d).rglob("__init__.py")
    }
    assert listed == folders, listed ^ folders
