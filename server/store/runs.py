"""Run folders on disk: listing, safe lookup by id, downloads (also of a run still being written).

A run id is accepted only if it matches :data:`RUN_ID_RE` (no dots, no slashes) and the folder it
names resolves to a direct child of the runs folder, so no request can reach outside it (``..``,
``%2e%2e``, absolute paths and symlinks pointing elsewhere all fail).
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from snakecpg.learning.config.records import from_record
from snakecpg.learning.record.files import (
    CONFIG_FILE,
    EVENTS_FILE,
    FLOOR_FILE,
    LOG_FILES,
    METRICS_FILE,
    PLOT_FILES,
    POSE_FILES,
    SUMMARY_FILE,
    even_indices,
    read_config,
    read_metrics,
    read_summary,
)
from snakecpg.learning.record.pose_log import whole_records
from snakecpg.learning.run.states import RunState
from snakecpg.learning.studies.film import FILM_FILE
from snakecpg.learning.studies.tables import table_plant
from snakecpg.server.live.status import Status

RUN_ID_RE = re.compile(r"^[0-9A-Za-z_-]{1,64}$")
# The run folder's file names are learning.record.files': LOG_FILES and POSE_FILES can be downloaded
# one by one (a live run's cut at their last complete line or record), and bundle.zip holds them all.
GROWING_FILES = (METRICS_FILE, EVENTS_FILE, FLOOR_FILE)
"""The logs a live run is still appending to: served up to their last complete line."""
BUNDLE_EXTRAS = (*PLOT_FILES, FILM_FILE)
BUNDLE = "bundle.zip"
"""The name of the download that holds every file of a run folder."""
MEDIA_TYPES = {
    METRICS_FILE: "text/csv",
    FLOOR_FILE: "text/csv",
    EVENTS_FILE: "application/x-ndjson",
    CONFIG_FILE: "application/json",
    SUMMARY_FILE: "application/json",
    **dict.fromkeys(POSE_FILES, "application/octet-stream"),
    BUNDLE: "application/zip",
    FILM_FILE: "video/mp4",
}
"""The media type each download is served as."""
DOWNLOAD_SCHEMAS = {
    "application/octet-stream": {"type": "string", "format": "binary"},
    "application/zip": {"type": "string", "format": "binary"},
    "video/mp4": {"type": "string", "format": "binary"},
    "text/csv": {"type": "string"},
    "application/x-ndjson": {"type": "string"},
    "application/json": {"type": "object"},
}
"""Each media type a download can have (:data:`MEDIA_TYPES`), with its body's OpenAPI schema; the
bytes first, so a generated client hands any download over as the file's bytes."""


class RunNotFound(LookupError):
    """No run folder with that id (or an id that is not acceptable)."""


def run_dir(runs_dir: Path, run_id: str) -> Path:
    """The folder of run ``run_id``, checked to be a real direct child of ``runs_dir``."""
    if not isinstance(run_id, str) or not RUN_ID_RE.fullmatch(run_id):
        raise RunNotFound("not a valid run id")
    root = runs_dir.resolve()
    path = (root / run_id).resolve()
    if path.parent != root or not path.is_dir() or not (path / CONFIG_FILE).is_file():
        raise RunNotFound(f"no run {run_id!r}")
    return path


def read_complete(path: Path) -> bytes:
    """The file's bytes up to its last newline: the complete lines of a log that may be growing."""
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.rfind(b"\n")
    return data[: end + 1] if end >= 0 else b""


def _last_line(path: Path, max_bytes: int = 4096) -> str | None:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - max_bytes))
            tail = fh.read().decode("utf-8", "replace")
    except OSError:
        return None
    lines = [line for line in tail.split("\n") if line.strip()]
    # A last line without its newline may be half written: use the one before.
    if lines and not tail.endswith("\n"):
        lines = lines[:-1]
    return lines[-1] if lines else None


def _sim_time_from_metrics(path: Path) -> float | None:
    line = _last_line(path)
    if line is None or line.startswith("t_s"):
        return 0.0 if line is not None else None
    try:
        return float(line.split(",", 1)[0])
    except ValueError:
        return None


def describe_run(path: Path, current: Status | None = None) -> dict[str, Any]:
    """One row of the runs table. ``current`` is the worker's status (it describes the live run)."""
    doc: dict[str, Any] = {}
    try:
        doc = read_config(path)
    except (OSError, ValueError):
        pass
    config = doc.get("config", {}) if isinstance(doc.get("config"), dict) else {}
    row: dict[str, Any] = {
        "run_id": path.name,
        "started_utc": doc.get("started_utc"),
        "seed": doc.get("seed"),
        "duration_s": config.get("duration_s"),
        "driver": doc.get("driver") if isinstance(doc.get("driver"), str) else None,
        "state": None,
        "sim_time_s": None,
        "failure": None,
        "files": sorted(p.name for p in path.iterdir() if p.is_file()),
    }
    summary_path = path / SUMMARY_FILE
    if current is not None and current.run_id == path.name and not summary_path.exists():
        row["state"] = current.state
        row["sim_time_s"] = current.sim_time_s
        row["current"] = True
        return row
    row["current"] = False
    summary = read_summary(path)
    if summary is not None:
        row["state"] = summary.get("state")
        row["sim_time_s"] = summary.get("sim_time_s")
        row["failure"] = summary.get("failure")
        return row
    # No (readable) summary and not the live run: the server stopped without closing it.
    row["state"] = RunState.INTERRUPTED
    row["sim_time_s"] = _sim_time_from_metrics(path / METRICS_FILE)
    return row


def list_runs(runs_dir: Path, current: Status | None = None) -> list[dict[str, Any]]:
    """Every run folder under ``runs_dir``, newest first."""
    if not runs_dir.is_dir():
        return []
    rows = []
    for path in runs_dir.iterdir():
        if path.is_dir() and RUN_ID_RE.fullmatch(path.name) and (path / CONFIG_FILE).is_file():
            try:
                row = describe_run(run_dir(runs_dir, path.name), current)
                row["_mtime_ns"] = (path / CONFIG_FILE).stat().st_mtime_ns
            except (RunNotFound, OSError):
                continue
            rows.append(row)
    # started_utc has whole seconds: the config.json's mtime orders runs started in the same second.
    rows.sort(key=lambda r: (r.get("started_utc") or "", r.pop("_mtime_ns")), reverse=True)
    return rows


def bundle(path: Path, live: bool) -> bytes:
    """A zip of the run folder's files; a live run's logs are cut at their last complete line (the
    pose log at its last whole record)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for name in (*LOG_FILES, *POSE_FILES, *BUNDLE_EXTRAS):
            file = path / name
            if not file.is_file():
                continue
            if live and name in GROWING_FILES:
                data = read_complete(file)
            elif live and name in POSE_FILES:
                data = whole_records(file)
            else:
                data = file.read_bytes()
            zf.writestr(f"{path.name}/{name}", data)
    return buf.getvalue()


def curve_columns(path: Path, points: int) -> dict[str, Any]:
    """The dashboard's curve columns (server.live.status.CURVE_COLUMNS) of a run's metrics.csv, at most
    ``points`` rows evenly spaced over the run (the last row always in); ``_rows``: how many rows
    the file had."""
    m = read_metrics(path)
    n = len(m.get("t_s", ()))
    idx = even_indices(n, points)
    deg = 180.0 / math.pi
    out: dict[str, Any] = {
        "t_s": m["t_s"][idx] if n else np.zeros(0),
        "_rows": n,
    }
    for name in ("w1", "w2", "w3", "friction", "reward", "td_error", "value", "target_deg", "s3", "s4"):
        out[name] = m[name][idx] if n else np.zeros(0)
    out["heading_deg"] = m["heading_rad"][idx] * deg if n else np.zeros(0)
    out["s1_deg"] = m["s1_rad"][idx] * deg if n else np.zeros(0)
    return out


def run_plant(path: Path) -> str:
    """Which shipped landscape table is the run's (:func:`snakecpg.learning.studies.tables.table_plant`;
    "ideal" where its config cannot be read)."""
    try:
        return table_plant(from_record(read_config(path)["config"]))
    except (OSError, ValueError, KeyError):
        return "ideal"
