"""The training worker: the one thread that owns MuJoCo and the Trainer.

The worker runs control steps, paced so that sim time tracks wall time x ``speed`` (or as fast as
possible), applies the commands that the web side put on its queue between two steps, keeps a status
snapshot that any thread may read, and publishes to the viewer at fixed wall-clock rates (never per
step): poses ~30 Hz, status ~4 Hz, curves and trail ~2-4 Hz.

Why the publishing happens here and not in a web thread: ``mj_step`` releases the GIL, and every
re-acquire waits for whichever Python thread holds it. A busy web thread would collapse the training
loop's speed; keeping the web side idle and doing the (cheap, ~0.2 ms) viewer updates in this thread,
a few dozen times per second, keeps the loop near its headless speed.
"""

from __future__ import annotations

import collections
import logging
import math
import queue
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from learning.config import ExperimentConfig
from learning.experiment import StepRecord, Trainer
from server.commands import (
    Command,
    CommandError,
    NewRun,
    Pause,
    Resume,
    SetFriction,
    SetSpeed,
    Shutdown,
    speed_label,
)
from server.history import DownsampledHistory, TrailBuffer
from sim.coupled import NumericalFault
from sim.model import SnakeModelConfig

log = logging.getLogger("snakecpg.server")

CURVE_COLUMNS = (
    "t_s",
    "w1",
    "w2",
    "w3",
    "friction",
    "reward",
    "td_error",
    "value",
    "heading_deg",
    "target_deg",
    "s1_deg",
    "s3",
    "s4",
)
"""Columns of the worker's downsampled curve history (one row per control step, decimated)."""

RTF_WINDOW_S = 2.0
"""The real-time factor in the status is measured over this much recent wall time."""
MAX_LAG_S = 0.25
"""A paced run that falls further behind its schedule than this is re-anchored (no catch-up burst)."""


@dataclass
class Frame:
    """What the viewer draws ~30 times a second. Shapes: 10 links then 20 wheels."""

    run_id: str
    sim_time_s: float
    positions: np.ndarray
    """World positions (30, 3) m: the 10 link bodies (each at its front joint) then the 20 wheels."""
    wxyzs: np.ndarray
    """Orientations (30, 4) as quaternions w, x, y, z."""
    motoneurons: np.ndarray
    """MN outputs (n_segments, 2): column 0 left, column 1 right."""
    centroid_xy: tuple[float, float]
    target_rad: float
    friction: float


class Publisher(Protocol):
    """Where the worker sends what viewers show. Every method is called from the worker thread."""

    def run_started(self, status: dict[str, Any]) -> None: ...

    def frame(self, frame: Frame) -> None: ...

    def status(self, status: dict[str, Any]) -> None: ...

    def curves(self, history: DownsampledHistory, motoneurons: np.ndarray | None) -> None: ...

    def trail(self, trail: TrailBuffer) -> None: ...


class NullPublisher:
    """A publisher that shows nothing (headless server, tests)."""

    def run_started(self, status: dict[str, Any]) -> None:
        pass

    def frame(self, frame: Frame) -> None:
        pass

    def status(self, status: dict[str, Any]) -> None:
        pass

    def curves(self, history: DownsampledHistory, motoneurons: np.ndarray | None) -> None:
        pass

    def trail(self, trail: TrailBuffer) -> None:
        pass


def _nlerp(q0: np.ndarray, q1: np.ndarray, alpha: float) -> np.ndarray:
    """Normalised linear interpolation of unit quaternions (n, 4), taking the short way round."""
    sign = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -1.0, 1.0)
    q = (1 - alpha) * q0 + alpha * sign * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class TrainingWorker(threading.Thread):
    """Owns the current :class:`Trainer`; see the module docstring.

    Other threads use only :meth:`submit`, :meth:`status` and :meth:`stop`.
    """

    def __init__(
        self,
        runs_dir: str | Path,
        base_config: ExperimentConfig,
        publisher: Publisher | None = None,
        autostart: bool = True,
        speed: float | None = 1.0,
        plots: bool = True,
        pose_hz: float = 30.0,
        status_hz: float = 4.0,
        curves_hz: float = 2.0,
        trail_hz: float = 4.0,
    ) -> None:
        super().__init__(name="snakecpg-trainer", daemon=True)
        self.runs_dir = Path(runs_dir)
        self.base_config = base_config
        self.publisher: Publisher = publisher or NullPublisher()
        self.autostart = autostart
        self.plots = plots
        self._speed = speed
        self._periods = {
            "frame": 1.0 / pose_hz,
            "status": 1.0 / status_hz,
            "curves": 1.0 / curves_hz,
            "trail": 1.0 / trail_hz,
        }
        self.commands: queue.Queue[Command] = queue.Queue()
        self._stop_event = threading.Event()
        self._lock = threading.Lock()
        self._trainer: Trainer | None = None
        self._run_open = False
        self._paused = False
        self._starting = autostart
        self._error: str | None = None
        self._force_step = False
        self._anchor = (0.0, 0.0)  # (wall s, sim s) the pacing counts from
        self._rtf_samples: collections.deque[tuple[float, float]] = collections.deque()
        self._awaiting_step: list[tuple[SetFriction, dict[str, Any]]] = []
        self.friction_latencies_s: collections.deque[float] = collections.deque(maxlen=200)
        """Wall time from each friction command's creation to the start of the step that applied it."""
        self._last_friction: dict[str, Any] | None = None
        self.history = DownsampledHistory(len(CURVE_COLUMNS))
        self.trail = TrailBuffer()
        # Poses of the last two steps, for smooth display when steps are slower than frames.
        self._pose_prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pose_cur: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pose_cur_wall = 0.0
        self._frame_dirty = False
        self._snapshot: dict[str, Any] = {}
        self.steps_done = 0
        self._published_curves_at = -1
        self._published_trail_at = -1
        self._update_snapshot()

    # ------------------------------------------------------------------ other threads
    def submit(self, command: Command) -> Future:
        """Queue ``command``; the returned future gets the worker's answer (a dict) or its error."""
        if command.reply is None:
            command.reply = Future()
        self.commands.put(command)
        return command.reply

    def status(self) -> dict[str, Any]:
        """A consistent copy of the current status (see :meth:`_update_snapshot` for the fields)."""
        with self._lock:
            snap = dict(self._snapshot)
            samples = list(self._rtf_samples)
        snap["real_time_factor"] = _window_rate(samples, time.perf_counter())
        return snap

    def stop(self, timeout: float = 30.0) -> None:
        """Ask the worker to end the current run cleanly (summary.json) and exit; wait for it."""
        self._stop_event.set()
        self.commands.put(Shutdown())
        if self.is_alive():
            self.join(timeout)

    # ------------------------------------------------------------------ the loop
    def run(self) -> None:
        try:
            if self.autostart:
                self._start_run(self.base_config)
            now = time.perf_counter()
            due = dict.fromkeys(self._periods, now)
            while not self._stop_event.is_set():
                now = time.perf_counter()
                wait = min(self._time_to_step(now), min(due.values()) - now)
                self._handle_commands(max(wait, 0.0))
                if self._stop_event.is_set():
                    break
                now = time.perf_counter()
                if self._time_to_step(now) <= 0.0:
                    self._step(now)
                    now = time.perf_counter()
                for what, t_due in due.items():
                    if now >= t_due:
                        self._publish(what, now)
                        period = self._periods[what]
                        due[what] = t_due + period if now - t_due < period else now + period
        except Exception:  # pragma: no cover - a bug; keep the server up and say so
            log.exception("training worker crashed")
            self._error = "training worker crashed; see the server log"
        finally:
            self._end_run("stopped")
            self._update_snapshot()
            self._fail_pending("server is shutting down")

    def _time_to_step(self, now: float) -> float:
        """Seconds until the next control step is due (0 if due now, inf if none will be)."""
        t = self._trainer
        if t is None or t.state != "running" or self._paused:
            return math.inf
        if self._force_step or self._speed is None:
            return 0.0
        anchor_wall, anchor_sim = self._anchor
        due = anchor_wall + (t.sim_time_s - anchor_sim) / self._speed
        if now - due > MAX_LAG_S:
            self._anchor = (now, t.sim_time_s)
            return 0.0
        return due - now

    def _reanchor(self) -> None:
        t = self._trainer
        self._anchor = (time.perf_counter(), t.sim_time_s if t is not None else 0.0)

    # ------------------------------------------------------------------ commands
    def _handle_commands(self, timeout: float) -> None:
        try:
            if timeout > 0:
                command = self.commands.get(timeout=min(timeout, 0.5))
            else:
                command = self.commands.get_nowait()
        except queue.Empty:
            return
        while True:
            self._apply(command)
            try:
                command = self.commands.get_nowait()
            except queue.Empty:
                return

    def _apply(self, command: Command) -> None:
        reply = command.reply
        try:
            result = self._dispatch(command)
        except Exception as exc:
            if reply is not None and not reply.done():
                reply.set_exception(exc)
            return
        self._update_snapshot()  # first, so a status read after the reply sees the change
        if reply is not None and result is not None and not reply.done():
            reply.set_result(result)

    def _dispatch(self, command: Command) -> dict[str, Any] | None:
        t = self._trainer
        if isinstance(command, Shutdown):
            return {}
        if isinstance(command, SetSpeed):
            self._speed = command.factor
            self._reanchor()
            return {"speed": speed_label(command.factor)}
        if isinstance(command, NewRun):
            self._end_run("stopped")
            if not self._start_run(command.config):
                raise CommandError(self._error or "the run could not be started")
            assert self._trainer is not None
            return {"run_id": self._trainer.run_id, "run_dir": str(self._trainer.run_dir)}
        if t is None or t.state != "running":
            state = "idle" if t is None else t.state
            raise CommandError(f"no run in progress (the current state is {state}); start a new run")
        if isinstance(command, Pause):
            self._paused = True
            return {"state": "paused"}
        if isinstance(command, Resume):
            self._paused = False
            self._reanchor()
            return {"state": "running"}
        if isinstance(command, SetFriction):
            applies_at = t.request_friction(command.value, source=command.source)
            info = {
                "value": float(command.value),
                "applies_at_s": round(applies_at, 6),
                "source": command.source,
                "applied": False,
            }
            self._last_friction = info
            if self._paused:
                return {**info, "run_id": t.run_id, "pending": True}
            # Step at once instead of waiting for the pacing: the change reaches the physics within
            # one step's compute time at every speed. The reply is sent after that step has begun.
            self._force_step = True
            self._awaiting_step.append((command, info))
            return None
        raise TypeError(f"unknown command {command!r}")  # pragma: no cover

    def _fail_pending(self, reason: str) -> None:
        for command, _ in self._awaiting_step:
            if command.reply is not None and not command.reply.done():
                command.reply.set_exception(CommandError(reason))
        self._awaiting_step.clear()
        while True:
            try:
                command = self.commands.get_nowait()
            except queue.Empty:
                break
            if command.reply is not None and not command.reply.done():
                command.reply.set_exception(CommandError(reason))

    # ------------------------------------------------------------------ runs
    def _start_run(self, cfg: ExperimentConfig) -> bool:
        """Start a run with ``cfg``; False (and the reason in the status's error) if that failed."""
        self._starting = True
        self._update_snapshot()
        try:
            trainer = Trainer(cfg, runs_dir=self.runs_dir, plots=self.plots)
        except Exception as exc:
            log.exception("could not start a run")
            self._error = f"could not start a run: {exc}"
            self._starting = False
            self._trainer = None
            self._update_snapshot()
            return False
        self.history.clear()
        self.trail.clear()
        self._pose_prev = self._pose_cur = None
        self._trainer = trainer
        self._run_open = True
        self._paused = False
        self._starting = False
        self._error = None
        self._last_friction = None
        with self._lock:
            self._rtf_samples.clear()
        self._reanchor()
        self._capture_pose()
        self._frame_dirty = True
        self._update_snapshot()
        log.info("run %s started in %s", trainer.run_id, trainer.run_dir)
        self.publisher.run_started(self.status())
        return True

    def _end_run(self, state: str) -> None:
        """Close the current run's files (idempotent)."""
        t = self._trainer
        if t is None or not self._run_open:
            return
        self._run_open = False
        try:
            t.close(state=state)
        except Exception as exc:  # a full disk must not take the server down
            log.exception("could not close run %s", t.run_id)
            self._error = f"could not finish the logs of {t.run_id}: {exc}"
        self._fail_pending_steps()
        self._update_snapshot()
        log.info("run %s ended: %s", t.run_id, t.state)

    def _fail_pending_steps(self) -> None:
        for command, _ in self._awaiting_step:
            if command.reply is not None and not command.reply.done():
                command.reply.set_exception(CommandError("the run ended before the change was applied"))
        self._awaiting_step.clear()

    # ------------------------------------------------------------------ stepping
    def _step(self, now: float) -> None:
        t = self._trainer
        assert t is not None
        self._force_step = False
        awaiting, self._awaiting_step = self._awaiting_step, []
        try:
            rec = t.step()
        except NumericalFault:
            rec = None  # the Trainer marked the run failed and logged why
        except Exception as exc:  # e.g. a full disk: fail this run, keep the server up
            log.exception("run %s: control step failed", t.run_id)
            rec = None
            if t.state == "running":
                try:
                    t.fail(f"{type(exc).__name__}: {exc}")
                except Exception:
                    t.state, t.failure = "failed", f"{type(exc).__name__}: {exc}"
        self.steps_done += 1
        if rec is not None:
            self._record(rec, now)
        # The pending friction changes were applied at the start of that step (Trainer._apply_events).
        replies = []
        for command, info in awaiting:
            latency = now - command.created_s
            self.friction_latencies_s.append(latency)
            info.update(applied=True, latency_ms=round(latency * 1e3, 3), applied_monotonic_s=now)
            self._last_friction = info
            replies.append((command, {**info, "run_id": t.run_id}))
        if t.state != "running":
            self._end_run(t.state)
        self._update_snapshot(rec)
        for command, reply in replies:  # after the snapshot, so a status read after the reply sees it
            if command.reply is not None and not command.reply.done():
                command.reply.set_result(reply)
        if t.state != "running":
            self.publisher.status(self.status())

    def _record(self, rec: StepRecord, now: float) -> None:
        w = rec.weights
        s = rec.features
        self.history.append(
            (
                rec.t_s,
                w[0],
                w[1],
                w[2],
                rec.friction,
                rec.reward,
                rec.td_error,
                rec.value,
                math.degrees(rec.heading_rad),
                rec.target_deg,
                math.degrees(s[0]),
                s[2],
                s[3],
            )
        )
        self.trail.append(rec.head_xy[0], rec.head_xy[1], rec.friction)
        with self._lock:
            samples = self._rtf_samples
            samples.append((now, rec.t_s))
            while len(samples) > 2 and now - samples[0][0] > RTF_WINDOW_S:
                samples.popleft()
        if self._speed is not None and self.trainer_dt / self._speed >= 2 * self._periods["frame"]:
            self._capture_pose()
        self._frame_dirty = True

    @property
    def trainer_dt(self) -> float:
        t = self._trainer
        return t.dt_s if t is not None else 0.1

    def _capture_pose(self) -> None:
        t = self._trainer
        if t is None:
            return
        positions, wxyzs = t.system.body_poses()
        pose = (positions, wxyzs, t.system.motoneurons())
        self._pose_prev = self._pose_cur or pose
        self._pose_cur = pose
        self._pose_cur_wall = time.perf_counter()

    # ------------------------------------------------------------------ status
    def _update_snapshot(self, rec: StepRecord | None = None) -> None:
        t = self._trainer
        if t is None:
            state = "starting" if self._starting else "idle"
        elif self._starting:
            state = "starting"
        elif t.state == "running":
            state = "paused" if self._paused else "running"
        else:
            state = t.state
        last = rec or (t.last if t is not None else None)
        snap: dict[str, Any] = {
            "run_id": t.run_id if t is not None else None,
            "state": state,
            "sim_time_s": round(t.sim_time_s, 6) if t is not None else 0.0,
            "duration_s": t.cfg.duration_s if t is not None else None,
            "friction": t.system.friction if t is not None else None,
            "target_heading_deg": t.target_deg if t is not None else None,
            "speed": speed_label(self._speed),
            "speed_factor": self._speed,
            "weights": None,
            "features": None,
            "heading_deg": None,
            "reward": None,
            "td_error": None,
            "failure": t.failure if t is not None else None,
            "error": self._error,
            "last_friction_change": dict(self._last_friction) if self._last_friction else None,
            "seed": t.cfg.seed if t is not None else None,
        }
        if last is not None:
            w = last.weights
            s = last.features
            snap["weights"] = {"w1": float(w[0]), "w2": float(w[1]), "w3": float(w[2])}
            snap["features"] = {
                "s1_deg": math.degrees(float(s[0])),
                "s2_rad": float(s[1]),
                "s3": float(s[2]),
                "s4": float(s[3]),
            }
            snap["heading_deg"] = math.degrees(last.heading_rad)
            snap["reward"] = float(last.reward)
            snap["td_error"] = float(last.td_error)
        elif t is not None:
            w = t.agent.weights
            snap["weights"] = {"w1": float(w[0]), "w2": float(w[1]), "w3": float(w[2])}
        with self._lock:
            self._snapshot = snap

    # ------------------------------------------------------------------ publishing
    def _publish(self, what: str, now: float) -> None:
        try:
            if what == "frame":
                frame = self._make_frame(now)
                if frame is not None:
                    self.publisher.frame(frame)
            elif what == "status":
                self.publisher.status(self.status())
            elif what == "curves":
                if self._trainer is not None and self._published_curves_at != self.steps_done:
                    self._published_curves_at = self.steps_done
                    self.publisher.curves(self.history, self._trainer.system.motoneurons())
            elif what == "trail":
                if self._published_trail_at != self.steps_done:
                    self._published_trail_at = self.steps_done
                    self.publisher.trail(self.trail)
        except Exception:  # a viewer problem must never stop training
            log.exception("publishing %s failed", what)

    def _make_frame(self, now: float) -> Frame | None:
        t = self._trainer
        if t is None or not self._frame_dirty:
            return None
        interpolate = (
            self._speed is not None
            and self._pose_prev is not None
            and self._pose_cur is not None
            and t.state == "running"
            and t.dt_s / self._speed >= 2 * self._periods["frame"]
        )
        if interpolate:
            step_wall = t.dt_s / self._speed
            alpha = min(1.0, max(0.0, (now - self._pose_cur_wall) / step_wall))
            p0, q0, m0 = self._pose_prev
            p1, q1, m1 = self._pose_cur
            positions = (1 - alpha) * p0 + alpha * p1
            wxyzs = _nlerp(q0, q1, alpha)
            mn = (1 - alpha) * m0 + alpha * m1
            self._frame_dirty = alpha < 1.0
        else:
            positions, wxyzs = t.system.body_poses()
            mn = t.system.motoneurons()
            self._frame_dirty = False
        model = t.cfg.system.model
        centroid = link_centres(positions[: model.n_links], wxyzs, model).mean(axis=0)
        return Frame(
            run_id=t.run_id,
            sim_time_s=t.sim_time_s,
            positions=positions,
            wxyzs=wxyzs,
            motoneurons=mn,
            centroid_xy=(float(centroid[0]), float(centroid[1])),
            target_rad=math.radians(t.target_deg),
            friction=t.system.friction,
        )


def _window_rate(samples: list[tuple[float, float]], now: float) -> float:
    """Sim seconds per wall second over the recent samples (wall s, sim s); 0 when nothing moves."""
    recent = [s for s in samples if now - s[0] <= RTF_WINDOW_S]
    if len(recent) < 2 or now - recent[-1][0] > 0.5:
        return 0.0
    wall = recent[-1][0] - recent[0][0]
    return (recent[-1][1] - recent[0][1]) / wall if wall > 0 else 0.0


def link_centres(positions: np.ndarray, wxyzs: np.ndarray, model: SnakeModelConfig) -> np.ndarray:
    """World (x, y) of the link centres (n, 2) from the link bodies' poses.

    A link body's origin is its front joint; the link extends ``link_length_m`` along its local -x.
    """
    n = len(positions)
    w, x, y, z = (wxyzs[:n, i] for i in range(4))
    axis_x = 1 - 2 * (y * y + z * z)
    axis_y = 2 * (x * y + w * z)
    half = model.link_length_m / 2
    return np.stack((positions[:, 0] - half * axis_x, positions[:, 1] - half * axis_y), axis=1)
