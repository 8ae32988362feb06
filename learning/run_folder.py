"""A run's folder on disk: written incrementally while the run goes, read back by plots and replays.

``DIR/<run_id>/``:

* ``config.json``: the resolved config, seed, package versions (written first);
* ``metrics.csv``: one row per control step (``log_every``), :data:`METRIC_COLUMNS`; rows are
  collected as whole lines and written in one call at least every :data:`FLUSH_INTERVAL_S` of wall
  time, so the file only ever ends at a line boundary (a kill cannot tear a row);
* ``events.jsonl``: run start, friction and target changes, interventions, failure, end (flushed
  per event);
* ``pose.bin``, ``motoneurons.bin``: the pose log (:mod:`learning.pose_log`), flushed with
  metrics.csv;
* ``summary.json``: written at the end (see :meth:`learning.experiment.Trainer.summary`);
* ``weights.png``, ``trajectory.png``: the paper's Figs. 5 and 6 (:mod:`learning.plots`).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from learning.pose_log import PoseLogWriter

METRIC_COLUMNS = (
    "t_s",
    "friction",
    "target_deg",
    "head_x_m",
    "head_y_m",
    "centroid_x_m",
    "centroid_y_m",
    "heading_rad",
    "s1_rad",
    "s2_rad",
    "s3",
    "s4",
    "u_ln",
    "u_rn",
    "reward",
    "td_error",
    "value",
    "w1",
    "w2",
    "w3",
)
"""Columns of metrics.csv. t_s is the sim time at the end of the control step; heading_rad the body's
heading (counter-clockwise from +x); s1..s4 the features eqs. (13)-(16) at that time; u_ln, u_rn the
drives applied during the step; reward eq. (9) and td_error eq. (2) of the step; w1..w3 after it."""

FLUSH_INTERVAL_S = 0.5
"""metrics.csv is flushed to disk at least this often (wall time)."""


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide the numbers."""
    out = {"python": platform.python_version()}
    for name in ("snakecpg", "mujoco", "numpy", "numba"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def new_run_id(seed: int) -> str:
    """A sortable, unique run id: UTC time, seed, and 4 random hex digits (not from the run's RNG)."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return f"{stamp}-s{seed}-{os.urandom(2).hex()}"


class RunFolder:
    """Writes one run's folder. Creating it writes config.json and opens the two logs."""

    def __init__(self, runs_dir: Path, run_id: str, config_doc: dict[str, Any]) -> None:
        self.path = Path(runs_dir) / run_id
        self.path.mkdir(parents=True, exist_ok=False)
        (self.path / "config.json").write_text(json.dumps(config_doc, indent=2) + "\n")
        # Unbuffered binary file: see the module docstring.
        self._metrics = open(self.path / "metrics.csv", "wb", buffering=0)
        self._metrics.write((",".join(METRIC_COLUMNS) + "\n").encode())
        self._rows: list[str] = []
        self._last_flush = time.perf_counter()
        self._events = open(self.path / "events.jsonl", "w")
        self.pose: PoseLogWriter | None = None

    def open_pose_log(self, nq: int, n_segments: int, dt_s: float, mn_every: int) -> None:
        """Start the pose log (pose.bin, motoneurons.bin), flushed together with metrics.csv."""
        self.pose = PoseLogWriter(self.path, nq, n_segments, dt_s, mn_every)

    def maybe_flush(self) -> None:
        """Write what was collected if the last write is :data:`FLUSH_INTERVAL_S` old: a step's row
        and its pose record reach the disk in the same flush."""
        now = time.perf_counter()
        if now - self._last_flush >= FLUSH_INTERVAL_S:
            self.flush()
            self._last_flush = now

    def add_row(self, values: Sequence[float], flush: bool = True) -> None:
        """Collect one metrics.csv row; write the collected rows (and pose records) if the last write
        is :data:`FLUSH_INTERVAL_S` old (unless ``flush`` is False: the caller calls
        :meth:`maybe_flush` once it has collected the whole step)."""
        self._rows.append(",".join(f"{v:.9g}" for v in values))
        if flush:
            self.maybe_flush()

    def add_pose(self, t_s: float, qpos: np.ndarray, motoneurons: np.ndarray | None) -> None:
        """Collect one pose record (see :meth:`learning.pose_log.PoseLogWriter.add`); written by the
        next flush."""
        if self.pose is not None:
            self.pose.add(t_s, qpos, motoneurons)

    def flush(self) -> None:
        """Write the metrics rows and pose records collected since the last flush (whole lines and
        records, one write call per file)."""
        if self._rows:
            self._metrics.write(("\n".join(self._rows) + "\n").encode())
            self._rows.clear()
        if self.pose is not None:
            self.pose.flush()

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        """Append an event at sim time ``t_s`` to events.jsonl and flush it."""
        doc = {"t_s": round(t_s, 6), "event": kind, **fields}
        self._events.write(json.dumps(doc) + "\n")
        self._events.flush()

    def close(self, summary: dict[str, Any]) -> None:
        """Write the last rows, close both logs and write summary.json."""
        self.flush()
        self._metrics.close()
        self._events.close()
        if self.pose is not None:
            self.pose.close()
        (self.path / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


# ------------------------------------------------------------------ reading
def even_indices(n: int, points: int) -> np.ndarray:
    """At most ``points`` indices into ``n`` rows, evenly spaced, the first and the last always in
    (the downsampling of every curve and path this project draws)."""
    if n <= 0:
        return np.zeros(0, dtype=int)
    return np.unique(np.append(np.linspace(0, n - 1, min(points, n)).astype(int), n - 1))


def read_metrics(run_dir: Path) -> dict[str, np.ndarray]:
    """metrics.csv as a dict of column arrays. A last line without its newline (a run killed while
    writing, which this project's writer avoids but other tools may not) is ignored."""
    text = (Path(run_dir) / "metrics.csv").read_text()
    lines = text.split("\n")
    header = lines[0].strip().split(",")
    body = [line for line in lines[1:-1] if line]  # lines[-1] is "" or an unterminated row
    data = np.loadtxt(body, delimiter=",", ndmin=2) if body else np.zeros((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}


def read_events(run_dir: Path) -> list[dict]:
    """events.jsonl as a list of dicts (a torn last line, after a crash, is skipped)."""
    out = []
    path = Path(run_dir) / "events.jsonl"
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
