"""The experiment runner: one continuing training run with a friction schedule, logged to a run folder.

A :class:`Trainer` owns one coupled system, one learner and one seeded random generator. ``step()``
advances one control interval (act, simulate, reward, learn, log). Headless training calls it in a
loop (:func:`run_experiment`); the dashboard's worker thread calls it too, applying user interventions
(friction changes) between steps.

Run folder ``DIR/<run_id>/``:

* ``config.json``: the resolved config, seed, package versions (written first);
* ``metrics.csv``: one row per control step (``log_every``), flushed about every 0.5 s of wall time;
* ``events.jsonl``: run start, friction and target changes, interventions, failure, end (flushed
  per event);
* ``summary.json``: written at the end (see :meth:`Trainer.summary`);
* ``weights.png``, ``trajectory.png``: the paper's Figs. 5 and 6 (unless plots are disabled).
"""

from __future__ import annotations

import collections
import json
import math
import os
import platform
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from learning import features as feat
from learning.agent import ActorCritic
from learning.config import MAX_FRICTION, ExperimentConfig, to_dict
from sim.coupled import CoupledSystem, NumericalFault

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

STATS_WINDOW_S = 200.0
"""Phase statistics in summary.json are over each phase's last 200 s."""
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


def _peak_rss_mb() -> float | None:
    """Peak resident memory of this process so far (MB), where the platform reports it."""
    try:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    except (ImportError, OSError):
        return None


def new_run_id(seed: int) -> str:
    """A sortable, unique run id: UTC time, seed, and 4 random hex digits (not from the run's RNG)."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return f"{stamp}-s{seed}-{os.urandom(2).hex()}"


@dataclass
class StepRecord:
    """What one control step produced (one metrics.csv row)."""

    t_s: float
    friction: float
    target_deg: float
    head_xy: tuple[float, float]
    centroid_xy: tuple[float, float]
    heading_rad: float
    features: np.ndarray
    u_ln: float
    u_rn: float
    reward: float
    td_error: float
    value: float
    weights: np.ndarray

    def row(self) -> list[float]:
        s = self.features
        w = self.weights
        return [
            self.t_s,
            self.friction,
            self.target_deg,
            self.head_xy[0],
            self.head_xy[1],
            self.centroid_xy[0],
            self.centroid_xy[1],
            self.heading_rad,
            s[0],
            s[1],
            s[2],
            s[3],
            self.u_ln,
            self.u_rn,
            self.reward,
            self.td_error,
            self.value,
            w[0],
            w[1],
            w[2],
        ]


class _Phase:
    """Running statistics of one phase (constant friction and target) over its last 200 s."""

    def __init__(self, start_s: float, friction: float, target_deg: float, maxlen: int) -> None:
        self.start_s = start_s
        self.friction = friction
        self.target_deg = target_deg
        self.window: collections.deque = collections.deque(maxlen=maxlen)
        self.end_s = start_s
        self.final_weights = [0.0, 0.0, 0.0]
        self._frozen: dict[str, Any] | None = None

    def freeze(self) -> None:
        """The phase has ended: keep its summary, drop the window (memory stays flat)."""
        self._frozen = self.summary()
        self.window = collections.deque(maxlen=1)

    def add(self, t_s: float, abs_err: float, along_m: float, reward: float, weights) -> None:
        self.window.append((t_s, abs_err, along_m, reward))
        self.end_s = t_s
        self.final_weights = [float(w) for w in weights]

    def summary(self) -> dict[str, Any]:
        if self._frozen is not None:
            return self._frozen
        rows = np.array(self.window) if self.window else np.zeros((0, 4))
        out: dict[str, Any] = {
            "start_s": round(self.start_s, 6),
            "end_s": round(self.end_s, 6),
            "friction": self.friction,
            "target_heading_deg": self.target_deg,
            "final_weights": self.final_weights,
        }
        if len(rows) >= 2:
            span = rows[-1, 0] - rows[0, 0]
            out["heading_error_deg_last200"] = float(np.degrees(rows[:, 1].mean()))
            out["forward_speed_mps_last200"] = float((rows[-1, 2] - rows[0, 2]) / span) if span > 0 else 0.0
            out["mean_reward_last200"] = float(rows[:, 3].mean())
            out["stats_window_s"] = float(span)
        else:
            out["heading_error_deg_last200"] = None
            out["forward_speed_mps_last200"] = None
            out["mean_reward_last200"] = None
            out["stats_window_s"] = 0.0
        return out


class Trainer:
    """One training run. Not thread-safe: one thread calls every method."""

    def __init__(
        self,
        cfg: ExperimentConfig,
        runs_dir: str | Path | None = None,
        run_id: str | None = None,
        plots: bool = True,
    ) -> None:
        self.cfg = cfg
        self.run_id = run_id or new_run_id(cfg.seed)
        self.plots = plots
        self.rng = np.random.default_rng(cfg.seed)
        self.system = CoupledSystem(cfg.system)
        self.agent = ActorCritic(cfg.learner, self.rng)
        self.dt_s = cfg.system.control_interval_s
        self.n_steps_total = int(round(cfg.duration_s / self.dt_s))
        self.step_index = 0
        self.state = "running"
        self.failure: str | None = None
        self.target_deg = cfg.target_heading_deg
        self.system.reset(
            heading_rad=math.radians(cfg.initial_heading),
            target_heading_rad=math.radians(self.target_deg),
        )
        self.system.set_friction(cfg.friction_schedule[0][1])
        self._pending_friction: list[tuple[float, str]] = []
        self._schedule = sorted(
            [(t, "friction", v) for t, v in cfg.friction_schedule[1:]]
            + [(t, "target", v) for t, v in cfg.target_schedule],
            key=lambda e: e[0],
        )
        self._schedule_pos = 0
        self._window_len = int(round(STATS_WINDOW_S / self.dt_s))
        self.phases: list[_Phase] = [_Phase(0.0, self.system.friction, self.target_deg, self._window_len)]
        self._features = self._observe()
        self.last: StepRecord | None = None
        self.wall_start = time.perf_counter()
        self.wall_time_s = 0.0
        self._closed = False
        self.run_dir: Path | None = None
        self._metrics = None
        self._rows: list[str] = []
        self._events = None
        if runs_dir is not None:
            self._open_run_dir(Path(runs_dir))

    # ------------------------------------------------------------ files
    def _open_run_dir(self, runs_dir: Path) -> None:
        self.run_dir = runs_dir / self.run_id
        self.run_dir.mkdir(parents=True, exist_ok=False)
        config_doc = {
            "run_id": self.run_id,
            "seed": self.cfg.seed,
            "config": to_dict(self.cfg),
            "versions": package_versions(),
            "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        (self.run_dir / "config.json").write_text(json.dumps(config_doc, indent=2) + "\n")
        # Unbuffered binary file: rows are collected as whole lines and written in one call per
        # flush, so the file only ever ends at a line boundary (a kill cannot tear a row).
        self._metrics = open(self.run_dir / "metrics.csv", "wb", buffering=0)
        self._metrics.write((",".join(METRIC_COLUMNS) + "\n").encode())
        self._last_flush = time.perf_counter()
        self._events = open(self.run_dir / "events.jsonl", "w")
        self.log_event(
            "run_started",
            seed=self.cfg.seed,
            friction=self.system.friction,
            target_heading_deg=self.target_deg,
            initial_heading_deg=self.cfg.initial_heading,
        )

    def flush(self) -> None:
        """Write the metrics rows collected since the last flush (whole lines, one write call)."""
        if self._metrics is not None and self._rows:
            self._metrics.write(("\n".join(self._rows) + "\n").encode())
            self._rows.clear()

    def log_event(self, kind: str, **fields: Any) -> None:
        """Append an event (with the current sim time) to events.jsonl and flush it."""
        if self._events is None:
            return
        doc = {"t_s": round(self.step_index * self.dt_s, 6), "event": kind, **fields}
        self._events.write(json.dumps(doc) + "\n")
        self._events.flush()

    # ------------------------------------------------------------ control
    @property
    def sim_time_s(self) -> float:
        return self.step_index * self.dt_s

    @property
    def finished(self) -> bool:
        return self.state != "running"

    def request_friction(self, mu: float, source: str = "user") -> float:
        """Ask for friction ``mu`` from the next control step on; return the sim time it applies at."""
        mu = float(mu)
        if not (math.isfinite(mu) and 0 < mu <= MAX_FRICTION):
            raise ValueError(f"friction must be in (0, {MAX_FRICTION}], got {mu!r}")
        self._pending_friction.append((mu, source))
        return self.sim_time_s

    def _start_phase(self) -> None:
        self.phases[-1].freeze()
        self.phases.append(_Phase(self.sim_time_s, self.system.friction, self.target_deg, self._window_len))

    def _apply_events(self) -> None:
        changed = False
        t = self.sim_time_s + 1e-9
        while self._schedule_pos < len(self._schedule) and self._schedule[self._schedule_pos][0] <= t:
            _, kind, value = self._schedule[self._schedule_pos]
            self._schedule_pos += 1
            if kind == "friction":
                old = self.system.friction
                self.system.set_friction(value)
                self.log_event("friction_changed", friction=value, previous=old, source="schedule")
            else:
                old_t = self.target_deg
                self.target_deg = float(value)
                self.system.set_target_heading(math.radians(value))
                self.log_event("target_changed", target_heading_deg=value, previous=old_t, source="schedule")
            changed = True
        for mu, source in self._pending_friction:
            old = self.system.friction
            self.system.set_friction(mu)
            self.log_event("friction_changed", friction=mu, previous=old, source=source)
            changed = True
        self._pending_friction.clear()
        if changed:
            # The features (s1 relative to the target) must see the new target too.
            self._features = self._observe()
            self._start_phase()

    def _observe(self) -> np.ndarray:
        """Features s1..s4 (eqs. 13-16) of the current state. Also keeps the link positions and the
        body heading they came from, so a step reads the bodies once."""
        s = self.system
        self._links = s.link_positions()
        self._heading = feat.body_heading(self._links)
        s3, s4 = feat.motoneuron_sums(s.motoneurons())
        return np.array(
            [
                feat.wrap_angle(self._heading - s.target_heading_rad),  # s1, eq. (13)
                feat.curvature(s.joint_angles()),
                s3,
                s4,
            ]
        )

    def step(self) -> StepRecord:
        """Advance one control interval: act, simulate, reward eq. (9), learn eqs. (2)-(8), log."""
        if self.state != "running":
            raise RuntimeError(f"run is {self.state}")
        self._apply_events()
        agent = self.agent
        try:
            u_l, u_r = agent.act(self._features)
            result = self.system.advance(u_l, u_r)
            r = feat.reward(
                result.head_velocity_along_mps,
                result.head_speed_across_abs_mps,
                result.torque_sq_sum,
                self.cfg.learner.torque_cost,
            )
            next_features = self._observe()
            value = agent.value
            actor_active = self.sim_time_s >= self.cfg.learner.actor_warmup_s
            delta = agent.learn(r, next_features, actor_active=actor_active)
            if not (
                math.isfinite(delta) and np.isfinite(agent.weights).all() and np.isfinite(next_features).all()
            ):
                raise NumericalFault(f"non-finite learner state at t = {self.sim_time_s + self.dt_s:.3f} s")
        except NumericalFault as exc:
            self.fail(str(exc))
            raise
        self.step_index += 1
        self._features = next_features
        s = self.system
        centroid = self._links.mean(axis=0)
        rec = StepRecord(
            t_s=self.sim_time_s,
            friction=s.friction,
            target_deg=self.target_deg,
            head_xy=(float(s.data.qpos[0]), float(s.data.qpos[1])),
            centroid_xy=(float(centroid[0]), float(centroid[1])),
            heading_rad=self._heading,
            features=next_features,
            u_ln=u_l,
            u_rn=u_r,
            reward=r,
            td_error=delta,
            value=value,
            weights=agent.weights.copy(),
        )
        self.last = rec
        tr = math.radians(self.target_deg)
        along = centroid[0] * math.cos(tr) + centroid[1] * math.sin(tr)
        self.phases[-1].add(rec.t_s, abs(next_features[0]), along, r, agent.weights)
        if self._metrics is not None and self.step_index % self.cfg.log_every == 0:
            self._rows.append(",".join(f"{v:.9g}" for v in rec.row()))
            now = time.perf_counter()
            if now - self._last_flush >= FLUSH_INTERVAL_S:
                self.flush()
                self._last_flush = now
        if self.step_index >= self.n_steps_total:
            self.state = "finished"
        return rec

    def fail(self, reason: str) -> None:
        """Mark the run failed (the reason goes to events.jsonl and summary.json)."""
        self.state = "failed"
        self.failure = reason
        self.log_event("run_failed", reason=reason)

    # ------------------------------------------------------------ ending
    def summary(self) -> dict[str, Any]:
        """The run's summary (also written to summary.json by :meth:`close`)."""
        wall = self.wall_time_s or (time.perf_counter() - self.wall_start)
        return {
            "run_id": self.run_id,
            "seed": self.cfg.seed,
            "state": self.state,
            "failure": self.failure,
            "sim_time_s": round(self.sim_time_s, 6),
            "wall_time_s": wall,
            "real_time_factor": self.sim_time_s / wall if wall > 0 else None,
            "peak_rss_mb": _peak_rss_mb(),
            "phases": [p.summary() for p in self.phases if p.end_s > p.start_s],
        }

    def close(self, state: str | None = None) -> dict[str, Any]:
        """Finish the run's files: flush logs, write summary.json and the plots. Idempotent."""
        if self._closed:
            return self.summary()
        self._closed = True
        self.wall_time_s = time.perf_counter() - self.wall_start
        if state is not None and self.state == "running":
            self.state = state
        summary = self.summary()
        if self.run_dir is not None:
            self.flush()
            self._metrics.close()
            self.log_event("run_ended", state=self.state, sim_time_s=summary["sim_time_s"])
            self._events.close()
            (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            if self.plots:
                from learning.plots import write_plots

                write_plots(self.run_dir)
        return summary


def run_experiment(
    cfg: ExperimentConfig,
    runs_dir: str | Path | None = None,
    plots: bool = True,
    progress: bool = False,
) -> tuple[Trainer, dict[str, Any]]:
    """Run ``cfg`` to the end, headless. Returns the trainer and its summary."""
    trainer = Trainer(cfg, runs_dir=runs_dir, plots=plots)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(cfg.duration_s), unit="sim s", dynamic_ncols=True)
    shown = 0
    try:
        while not trainer.finished:
            rec = trainer.step()
            if bar is not None and rec.t_s - shown >= 1.0:
                bar.update(int(rec.t_s - shown))
                shown = int(rec.t_s)
                wall = time.perf_counter() - trainer.wall_start
                w = rec.weights
                bar.set_postfix_str(
                    f"rtf={rec.t_s / wall:.1f} mu={rec.friction:g} "
                    f"err={math.degrees(rec.features[0]):+.1f}deg "
                    f"w=({w[0]:+.4f},{w[1]:+.4f},{w[2]:+.4f})"
                )
    except NumericalFault:
        pass
    except KeyboardInterrupt:
        trainer.close(state="interrupted")
        raise
    finally:
        if bar is not None:
            bar.close()
    return trainer, trainer.close()
