"""Films made by the dashboard: ``POST /api/runs/{run_id}/film`` renders a run (or a stretch of it)
into its folder's film.mp4 in a bounded background job.

A film job is ``python -m snakecpg.learning.studies.film RUN_DIR ... --progress-json --json`` in a
process of its own (MuJoCo's offscreen renderer needs ``MUJOCO_GL=egl`` set before mujoco is
imported, and the server imported it long ago), run at a lower CPU priority (``nice`` 10) with Mesa's
software rasteriser on one thread (``LP_NUM_THREADS=1``), so a film takes at most one core's spare
time from the live run beside it (docs/performance.md#films). It writes film.part.mp4 and renames it
film.mp4 only when the film is whole, so a download never gets half a film. One film renders at a
time in the whole server (each one is a core on this project's 2-core machines); a second is refused
(409) until it ends or is cancelled.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from snakecpg.learning.studies.film import FILM_FILE, film_argv, film_process

FILM_PART_FILE = "film.part.mp4"
"""The film being rendered, in the run's folder; renamed film.mp4 when whole."""
MAX_JOB_FRAMES = 18_000
"""The most frames one film job renders (10 min of video at 30 fps; about 15 min on an idle 2-core
machine at 640x480, 48 ms a frame)."""
MAX_JOB_PIXELS = 1280 * 720
"""The largest frame a film job renders (the command line allows up to 1920x1080)."""
FilmState = Literal["rendering", "finished", "failed", "cancelled"]


class FilmBusy(RuntimeError):
    """A film is rendering already (one at a time in the server)."""


@dataclass
class FilmJob:
    """One film job: what was asked, its process, and how far it got."""

    run_id: str
    run_dir: Path
    request: dict[str, Any]
    """from_s, to_s, fps, width, height, ghost (a run id or None), as rendered."""
    frames: int
    proc: subprocess.Popen | None = None
    state: FilmState = "rendering"
    frames_done: int = 0
    error: str | None = None
    started_s: float = field(default_factory=time.time)
    """Unix time the job started."""
    ended_s: float | None = None
    stderr_tail: deque = field(default_factory=lambda: deque(maxlen=20))

    @property
    def wall_s(self) -> float:
        """Seconds the job has run (until it ended)."""
        return (self.ended_s if self.ended_s is not None else time.time()) - self.started_s


class FilmJobs:
    """The film jobs of this server, the latest per run; at most one rendering at a time.
    Thread-safe (API handlers start and read jobs, a reader thread per job follows its process)."""

    def __init__(self, nice: int = 10) -> None:
        self.nice = nice
        self._jobs: dict[str, FilmJob] = {}
        self._lock = threading.Lock()

    def get(self, run_id: str) -> FilmJob | None:
        with self._lock:
            return self._jobs.get(run_id)

    def start(
        self,
        run_id: str,
        run_dir: Path,
        request: dict[str, Any],
        frames: int,
        ghost_dir: Path | None = None,
    ) -> FilmJob:
        """Start rendering ``request`` (checked already: :func:`snakecpg.learning.studies.film.film_plan`)
        of the run in ``run_dir``; FilmBusy if a film renders now."""
        args = argparse.Namespace(
            run_dir=run_dir, start_s=float(request["from_s"]), end_s=float(request["to_s"]),
            fps=float(request["fps"]), size=(int(request["width"]), int(request["height"])),
            out=str(run_dir / FILM_PART_FILE), ghost=ghost_dir, quiet=True, progress_json=True, json=True,
        )  # fmt: skip
        cmd, env = film_process(film_argv(args))
        nice = shutil.which("nice")
        if nice is not None and self.nice:
            cmd = [nice, "-n", str(self.nice), *cmd]
        env["LP_NUM_THREADS"] = "1"
        with self._lock:
            busy = next((j for j in self._jobs.values() if j.state == "rendering"), None)
            if busy is not None:
                raise FilmBusy(
                    f"a film of run {busy.run_id} is rendering ({busy.frames_done} of {busy.frames} "
                    "frames); one film renders at a time: wait for it or cancel it "
                    f"(DELETE /api/runs/{busy.run_id}/film)"
                )
            job = FilmJob(run_id=run_id, run_dir=run_dir, request=dict(request), frames=frames)
            job.proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                env=env,
                start_new_session=True,
                text=True,
            )
            self._jobs[run_id] = job
        threading.Thread(target=self._follow_stderr, args=(job,), daemon=True, name="film-stderr").start()
        threading.Thread(target=self._follow, args=(job,), daemon=True, name="film").start()
        return job

    def cancel(self, run_id: str) -> FilmJob | None:
        """Stop the run's film if it is rendering (its partial file is removed). The job, or None
        if none renders for that run."""
        with self._lock:
            job = self._jobs.get(run_id)
            if job is None or job.state != "rendering":
                return None
            job.state = "cancelled"
        _kill(job.proc)
        return job

    def stop_all(self, timeout_s: float = 10.0) -> None:
        """Cancel every film still rendering (the server is stopping)."""
        with self._lock:
            run_ids = [j.run_id for j in self._jobs.values() if j.state == "rendering"]
        for run_id in run_ids:
            job = self.cancel(run_id)
            if job is not None and job.proc is not None:
                try:
                    job.proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    pass

    # ------------------------------------------------------------------ following a job
    def _follow_stderr(self, job: FilmJob) -> None:
        assert job.proc is not None and job.proc.stderr is not None
        for line in job.proc.stderr:
            if line.strip():
                job.stderr_tail.append(line.rstrip())

    def _follow(self, job: FilmJob) -> None:
        """Read the job's progress lines until its process ends, then settle its state."""
        proc = job.proc
        assert proc is not None and proc.stdout is not None
        result = None
        for line in proc.stdout:
            try:
                doc = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "frames_done" in doc:
                job.frames_done = int(doc["frames_done"])
            elif "path" in doc:
                result = doc
        code = proc.wait()
        part = job.run_dir / FILM_PART_FILE
        with self._lock:
            job.ended_s = time.time()
            if job.state == "cancelled":
                part.unlink(missing_ok=True)
                return
            if code == 0 and result is not None and part.is_file():
                os.replace(part, job.run_dir / FILM_FILE)
                job.state = "finished"
                job.frames_done = int(result.get("frames", job.frames))
                return
            job.state = "failed"
            lines = [ln for ln in job.stderr_tail if ln.startswith("snakecpg film:")]
            tail = lines[-1] if lines else (job.stderr_tail[-1] if job.stderr_tail else "")
            job.error = f"the film process ended with exit status {code}" + (f": {tail}" if tail else "")
        part.unlink(missing_ok=True)


def _kill(proc: subprocess.Popen | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
