"""The server's old flat module names still import (users' scripts), with every public name of their
new homes, and ``python -m <old name>`` still runs the tool."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from snakecpg.server._moved import moved

MOVED = moved()

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_module_name_holds_its_new_homes_public_names(old):
    module = importlib.import_module(old)
    file = ROOT / (old.removeprefix("snakecpg.").replace(".", "/") + ".py")
    assert not file.exists()  # a name only, no file left behind
    for home in MOVED[old]:
        new = importlib.import_module(home)
        public = getattr(new, "__all__", None) or [n for n in vars(new) if not n.startswith("_")]
        assert public
        for name in public:
            assert getattr(module, name) is getattr(new, name), (old, name)


def test_the_old_names_users_import_resolve_to_the_same_objects():
    from snakecpg.server.live.worker import TrainingWorker
    from snakecpg.server.store.poses import RunPoses
    from snakecpg.server.viewer.views import ViewRegistry

    assert importlib.import_module("snakecpg.server.worker").TrainingWorker is TrainingWorker
    timeline = importlib.import_module("snakecpg.server.timeline")  # split in two: both halves are there
    assert timeline.RunPoses is RunPoses and timeline.ViewRegistry is ViewRegistry
    from snakecpg.server.viewer import ViserViewer
    from snakecpg.server.viewer.viewer import ViserViewer as new_viewer

    assert ViserViewer is new_viewer


def test_python_dash_m_an_old_tool_name_runs_the_tool():
    out = subprocess.run(
        [sys.executable, "-m", "snakecpg.server.bench", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "usage: python -m snakecpg.server.tools.bench" in out.stdout and "--scrub" in out.stdout
