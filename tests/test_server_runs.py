"""Run folders: safe lookup, listing (incl. interrupted runs), complete-line reads, bundles."""

import io
import json
import os
import zipfile

import pytest

from snakecpg.server.live.status import Status
from snakecpg.server.store import runs


def make_run(
    root, run_id, summary=None, metrics="t_s,friction\n0.1,1\n0.2,1\n", started="2026-01-01T00:00:00+00:00"
):
    d = root / run_id
    d.mkdir()
    (d / "config.json").write_text(
        json.dumps({"run_id": run_id, "seed": 3, "started_utc": started, "config": {"duration_s": 9.0}})
    )
    (d / "metrics.csv").write_text(metrics)
    (d / "events.jsonl").write_text('{"t_s": 0.0, "event": "run_started"}\n')
    if summary is not None:
        (d / "summary.json").write_text(json.dumps(summary))
    return d


@pytest.mark.parametrize(
    "bad",
    ["..", ".", "../x", "a/b", "%2e%2e", "", "x" * 65, "a b", "/etc", "a\\b", "a\x00b", "run.1"],
)
def test_bad_ids_are_refused(tmp_path, bad):
    with pytest.raises(runs.RunNotFound):
        runs.run_dir(tmp_path, bad)


def test_unknown_and_incomplete_folders_are_not_runs(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(runs.RunNotFound):
        runs.run_dir(tmp_path, "empty")  # no config.json
    with pytest.raises(runs.RunNotFound):
        runs.run_dir(tmp_path, "missing")


def test_symlink_out_of_the_runs_folder_is_refused(tmp_path):
    outside = tmp_path / "outside"
    root = tmp_path / "runs"
    root.mkdir()
    make_run(tmp_path, "outside")
    os.symlink(outside, root / "sneaky")
    with pytest.raises(runs.RunNotFound):
        runs.run_dir(root, "sneaky")
    assert [r["run_id"] for r in runs.list_runs(root)] == []


def test_list_runs_states(tmp_path):
    make_run(
        tmp_path, "a-finished", {"state": "finished", "sim_time_s": 9.0}, started="2026-01-01T00:00:01+00:00"
    )
    make_run(
        tmp_path,
        "b-interrupted",
        metrics="t_s,friction\n0.1,1\n0.2,1\n0.3,",
        started="2026-01-01T00:00:02+00:00",
    )
    make_run(tmp_path, "c-live", started="2026-01-01T00:00:03+00:00")
    current = Status(run_id="c-live", state="running", sim_time_s=1.5)
    rows = {r["run_id"]: r for r in runs.list_runs(tmp_path, current)}
    assert [r["run_id"] for r in runs.list_runs(tmp_path, current)] == [
        "c-live",
        "b-interrupted",
        "a-finished",
    ]
    assert rows["a-finished"]["state"] == "finished" and rows["a-finished"]["sim_time_s"] == 9.0
    # No summary.json and not the live run: interrupted, with the last complete metrics row's time.
    assert rows["b-interrupted"]["state"] == "interrupted" and rows["b-interrupted"]["sim_time_s"] == 0.2
    assert rows["c-live"]["state"] == "running" and rows["c-live"]["current"] is True
    assert rows["c-live"]["seed"] == 3 and rows["c-live"]["duration_s"] == 9.0


def test_read_complete_and_bundle_of_a_live_run(tmp_path):
    d = make_run(tmp_path, "live", metrics="t_s,friction\n0.1,1\n0.2,")
    assert runs.read_complete(d / "metrics.csv") == b"t_s,friction\n0.1,1\n"
    data = runs.bundle(d, live=True)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        names = sorted(zf.namelist())
        assert names == ["live/config.json", "live/events.jsonl", "live/metrics.csv"]
        assert zf.read("live/metrics.csv") == b"t_s,friction\n0.1,1\n"
