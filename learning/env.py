"""The CPG-coupled snake as a Gymnasium environment, ``snakecpg/CPGSnake-v0``: the project's plant
(:class:`~snakecpg.learning.run.plant.Plant`) driven by any policy.

* **Action**: the two tonic drives (u_LN, u_RN) for one control interval (0.1 s by default), a
  :class:`gymnasium.spaces.Box` in [:data:`~snakecpg.learning.learner.actor_critic.DRIVE_FLOOR`,
  :data:`~snakecpg.learning.learner.actor_critic.DRIVE_CEILING`]; values outside are clipped to it,
  as the paper's learner clips its noisy drive.
* **Observation** (``observation=``): ``"paper"``, the features s1..s4 of eqs. (13)-(16) (s1 the
  heading error, rad; s2 the body curvature, rad; s3, s4 the left and right motoneuron sums);
  ``"learner"``, those and s5, the links' centroid velocity along the target (m/s), what the
  project's learner sees; ``"rich"``, s1..s5, cos s1, sin s1 and the 9 joint angles (rad).
* **Reward**: eq. (9) over the interval, exactly as a training run computes it
  (:func:`~snakecpg.learning.learner.features.interval_reward` with the config's ``learner.torque_cost``).
* **Episode**: the config's ``duration_s`` (the paper's 3000 s), then ``truncated``; the task is a
  continuing one, so ``terminated`` is only for a run whose physics failed (``info["failure"]``).
* **Options of reset** (``options=``): ``friction`` (a constant friction), ``friction_schedule``,
  ``target_heading_deg``, ``target_schedule``, ``initial_heading_deg``, ``floor_patches``,
  ``duration_s`` (text forms as in the config), and ``config``, a table of any
  :class:`~snakecpg.learning.config.run.RunConfig` fields; all validated (ConfigError, a ValueError).
* **During an episode**: :meth:`CPGSnakeEnv.set_friction`, :meth:`~CPGSnakeEnv.set_target`,
  :meth:`~CPGSnakeEnv.change_floor` apply between two intervals, at once, and return the new
  observation (a target change moves s1).
* **Seeding**: ``reset(seed=s)`` makes the episode's config seed ``s`` and ``np_random`` numpy's
  ``default_rng(s)``, the very generator a training run of seed ``s`` gives its learner; without a
  seed the first episode takes the config's seed and each later one the previous seed + 1. The plant
  itself draws no random numbers.
* **Rendering**: ``render_mode="rgb_array"`` makes :meth:`CPGSnakeEnv.render` return the scene now
  as a (height, width, 3) uint8 frame (``render_size``, default 640 x 480), the camera following the
  body (:mod:`snakecpg.sim.render`: with no display, ``MUJOCO_GL=egl`` must be set before mujoco is
  imported); ``metadata["render_fps"]`` is one frame per control interval, so Gymnasium's
  ``RecordVideo`` plays an episode at the speed it ran. ``render_mode="human"`` opens MuJoCo's
  viewer window and updates it every step, where a display exists (a clear RenderError where none
  does; not run on this project's display-less machines).
* **Run folders**: with ``runs_dir``, each episode writes a run folder with a training run's files
  (metrics.csv, events.jsonl, config.json with ``driver``, summary.json, floor.csv, the pose log),
  which the dashboard lists and its timeline scrubs. The learner's columns (td_error, value,
  w1..w3) are NaN unless the policy reports them for the step just taken with
  :meth:`CPGSnakeEnv.record_learner`; so the paper's learner driven through this environment writes
  a metrics.csv byte-identical to ``snakecpg train`` (:func:`drive_with_learner`, docs/gym.md).

Importing this module registers the environment (``gymnasium.make("snakecpg/CPGSnake-v0")``);
``import snakecpg`` does too when gymnasium is imported first, and
``gymnasium.make("snakecpg:snakecpg/CPGSnake-v0")`` imports it itself.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the gym extra not installed
    raise ImportError(
        "the Gymnasium environment needs gymnasium: pip install 'snakecpg[gym]' (or '.[gym]' in a checkout)"
    ) from exc

from snakecpg import register_env
from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.validate import from_dict, merge, to_dict
from snakecpg.learning.learner.actor_critic import DRIVE_CEILING, DRIVE_FLOOR, ActorCritic
from snakecpg.learning.run.floor import FloorError
from snakecpg.learning.run.plant import Plant
from snakecpg.learning.run.states import RunState
from snakecpg.learning.run.step import StepRecord
from snakecpg.sim.coupled import NumericalFault
from snakecpg.sim.floor import Patch, parse_patches
from snakecpg.sim.render import FrameRenderer, RenderError, check_size

OBSERVATIONS = ("paper", "learner", "rich")
RESET_OPTIONS = (
    "friction",
    "friction_schedule",
    "target_heading_deg",
    "target_schedule",
    "initial_heading_deg",
    "floor_patches",
    "duration_s",
    "config",
)


def _patch(patch: Patch | dict | str) -> Patch:
    """A patch from a Patch, its fields as a table, or its text form ("disc x=5 y=0 r=2 mu=0.1")."""
    if isinstance(patch, Patch):
        return patch
    if isinstance(patch, str):
        try:
            (fields,) = parse_patches(patch)
        except ValueError as exc:
            raise FloorError(f"patch: {exc} (one patch's text, e.g. 'disc x=5 y=0 r=2 mu=0.1')") from None
        return Patch(**fields)
    if isinstance(patch, dict):
        try:
            return Patch(**patch)
        except (TypeError, ValueError) as exc:
            raise FloorError(f"patch: {exc}") from None
    raise FloorError(f"patch: a Patch, a table of its fields or its text, not {patch!r}")


class CPGSnakeEnv(gym.Env):
    """The CPG-coupled snake (see the module). ``config``: the run's config (default the paper's
    experiment, :class:`~snakecpg.learning.config.run.RunConfig`); ``observation``: ``"paper"``,
    ``"learner"`` or ``"rich"``; ``runs_dir``: write each episode's run folder there; ``driver``: the
    policy's name, config.json's ``driver``; ``plots``: draw the run folder's weights.png and
    trajectory.png when an episode ends, as a training run does."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        config: RunConfig | dict | None = None,
        observation: str = "paper",
        runs_dir: str | Path | None = None,
        driver: str = "gymnasium",
        plots: bool = True,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode: None or one of {self.metadata['render_modes']}, not {render_mode!r}"
            )
        check_size(*render_size)
        if render_mode == "human" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise RenderError(
                "render_mode 'human' opens MuJoCo's viewer window and needs a display (DISPLAY is unset "
                "here): use render_mode='rgb_array' for frames, or watch the env in the browser with "
                "snakecpg.server.viewer.watch.LiveView (docs/gym.md)"
            )
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation: one of {', '.join(OBSERVATIONS)}, not {observation!r}")
        if config is None:
            config = RunConfig()
        elif isinstance(config, dict):
            config = from_dict(RunConfig, config)
        elif not isinstance(config, RunConfig):
            raise ConfigError(f"config: a RunConfig or a table of its fields, not {config!r}")
        self.base_config = config
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        """(width, height) of a rendered frame (px)."""
        self.metadata = {**self.metadata, "render_fps": round(1.0 / config.system.control_interval_s)}
        self._renderer: FrameRenderer | None = None
        self._window: Any = None
        """MuJoCo's passive viewer (render_mode "human"), opened by the first render()."""
        self.observation = observation
        self.runs_dir = None if runs_dir is None else Path(runs_dir)
        self.driver = driver
        self.plots = plots
        self.action_space = spaces.Box(DRIVE_FLOOR, DRIVE_CEILING, shape=(2,), dtype=np.float64)
        size = {"paper": 4, "learner": 5, "rich": 7 + config.system.model.n_links - 1}[observation]
        low = np.full(size, -np.inf)
        high = np.full(size, np.inf)
        low[0], high[0] = -math.pi, math.pi
        low[1:4] = 0.0  # the curvature and the motoneuron sums are sums of magnitudes
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.plant: Plant | None = None
        """The episode's plant (None before the first reset)."""
        self.config: RunConfig | None = None
        """The episode's config (the base config with the reset's options)."""
        self._seed: int | None = None
        self._pending: tuple[StepRecord, Any] | None = None

    # ------------------------------------------------------------ the Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: a fresh plant with the base config, the ``options`` (see the module) and
        the seed; close the previous episode's run folder. Returns (observation, info)."""
        bad_seed = isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        if seed is not None and bad_seed:
            raise ValueError(f"seed: a non-negative integer, not {seed!r}")
        if seed is None:
            seed = self.base_config.seed if self._seed is None else self._seed + 1
        cfg = self._episode_config(int(seed), options or {})
        self._end_episode(RunState.STOPPED)
        super().reset(seed=int(seed))
        self._seed = int(seed)
        self.config = cfg
        self.plant = Plant(cfg, runs_dir=self.runs_dir, driver=self.driver, plots=self.plots)
        self.plant.observe()
        self._close_renderer()  # the new plant has a model of its own
        return self._observation(), self._info()

    def step(self, action):
        """One control interval at drives ``action`` (u_LN, u_RN). Returns (observation, reward,
        terminated, truncated, info). info has ``t_s`` (sim time after it, s); ``features``, s1..s5
        now, after the changes due at ``t_s`` (what the observation shows); ``interval_features``,
        s1..s5 at the interval's end before those changes (the s(t+1) of the TD error eq. (2), as a
        training run learns; the two differ only where the target changed); ``friction``,
        ``head_friction`` and, for a failed run, ``failure``."""
        plant = self.plant
        if plant is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if plant.finished:
            raise gym.error.ResetNeeded(f"the episode has ended ({plant.state}): call reset()")
        u = np.asarray(action, dtype=np.float64)
        if u.shape != (2,) or not np.isfinite(u).all():
            raise ValueError(f"action: two finite drives (u_LN, u_RN), not {action!r}")
        u_l, u_r = (min(max(float(v), DRIVE_FLOOR), DRIVE_CEILING) for v in u)
        self._log_pending()
        try:
            rec = plant.step(u_l, u_r)
        except NumericalFault as exc:
            info = self._info()
            info["failure"] = str(exc)
            self._end_episode(None)
            return self._observation(), 0.0, True, False, info
        self._pending = (rec, plant.phases[-1])
        if not plant.finished:
            plant.observe()  # the changes due at the new time: the observation shows them
        info = self._info()
        info["interval_features"] = rec.features.copy()
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(rec.reward), False, plant.finished, info

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"`` the scene now, a (height, width, 3) uint8 frame, the camera
        following the body's centroid; with "human", MuJoCo's viewer window shows it (opened on the
        first call; step() calls this itself) and None is returned; None without a render mode. Raises
        :class:`~snakecpg.sim.render.RenderError` where no OpenGL context can be made."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self.plant is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        system = self.plant.system
        if self.render_mode == "human":
            if self._window is None:
                import mujoco.viewer

                self._window = mujoco.viewer.launch_passive(system.model, system.data)
            self._window.sync()
            return None
        if self._renderer is None:
            self._renderer = FrameRenderer(system.model, *self.render_size)
        return self._renderer.frame(system.data, system.link_positions().mean(axis=0))

    def close(self) -> None:
        """Finish the episode's run folder (its last row and summary.json) and free the renderer."""
        self.end_episode()
        self._close_renderer()
        super().close()

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None

    def end_episode(self) -> dict[str, Any] | None:
        """Finish the episode now (a running one as stopped) and return its summary (summary.json's);
        None without an episode. reset() and close() call it."""
        return self._end_episode(RunState.STOPPED)

    # ------------------------------------------------------------ changes during an episode
    def set_friction(self, mu: float):
        """Friction ``mu`` from now on (between two intervals); returns the observation."""
        self._live().floor.request_friction(mu, source="env")
        self.plant.apply_events()
        return self._observation()

    def set_target(self, target_deg: float):
        """Target heading ``target_deg`` (degrees from +x) from now on; returns the observation (its s1
        is relative to the new target)."""
        self._live().request_target(target_deg, source="env")
        self.plant.apply_events()
        return self._observation()

    def change_floor(
        self, op: str, patch: Patch | dict | str | None = None, patch_id: int | None = None
    ) -> tuple[int | None, np.ndarray]:
        """Change the floor from now on: ``add`` a patch (a Patch, its fields or its text), ``update``
        patch ``patch_id`` to ``patch``, ``remove`` it, or ``clear`` the floor. Returns (the patch's
        id, the observation); :class:`~snakecpg.learning.run.floor.FloorError` if it cannot be made."""
        plant = self._live()
        new_id = plant.floor.request(op, None if patch is None else _patch(patch), patch_id, source="env")
        plant.apply_events()
        return new_id, self._observation()

    def record_learner(self, td_error: float, value: float, weights) -> None:
        """Report the learner's state for the step just taken: its TD error, V(s(t)) and weights,
        written in that step's metrics.csv row (and its phase's final weights)."""
        if self._pending is None:
            raise RuntimeError("record_learner() reports on the step just taken: call step() first")
        rec = self._pending[0]
        rec.td_error, rec.value = float(td_error), float(value)
        rec.weights = np.array(weights, dtype=float)

    # ------------------------------------------------------------ inside
    def _live(self) -> Plant:
        if self.plant is None or self.plant.finished:
            raise gym.error.ResetNeeded("no episode is running: call reset()")
        return self.plant

    def _episode_config(self, seed: int, options: dict[str, Any]) -> RunConfig:
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ConfigError(f"options: unknown {', '.join(unknown)} (known: {', '.join(RESET_OPTIONS)})")
        override: dict[str, Any] = dict(options.get("config") or {})
        for name in RESET_OPTIONS[1:-1]:
            if name in options:
                override[name] = options[name]
        if "friction" in options:
            override["friction_schedule"] = [[0.0, options["friction"]]]
        if "floor_patches" in override and not isinstance(override["floor_patches"], str):
            override["floor_patches"] = [
                to_dict(p) if isinstance(p, Patch) else p for p in override["floor_patches"]
            ]
        override["seed"] = seed
        return from_dict(RunConfig, merge(to_dict(self.base_config), override))

    def _observation(self) -> np.ndarray:
        plant = self.plant
        f = plant.features
        if self.observation == "paper":
            return f[:4].copy()
        if self.observation == "learner":
            return f.copy()
        return np.concatenate([f, [math.cos(f[0]), math.sin(f[0])], plant.system.joint_angles()])

    def _info(self) -> dict[str, Any]:
        plant = self.plant
        last = plant.last
        under_head = None if last is None else last.head_friction
        return {
            "t_s": plant.sim_time_s,
            "features": plant.features.copy(),
            "friction": plant.friction,
            "head_friction": plant.friction if under_head is None else under_head,
            "run_dir": plant.run_dir,
        }

    def _log_pending(self) -> None:
        if self._pending is not None:
            rec, phase = self._pending
            self._pending = None
            self.plant.log(rec, phase)

    def _end_episode(self, state: RunState | None) -> dict[str, Any] | None:
        plant = self.plant
        if plant is None:
            return None
        self._log_pending()
        return plant.close(state)


def drive_with_learner(env: CPGSnakeEnv, seed: int | None = None) -> dict[str, Any] | None:
    """Run one whole episode of ``env`` with the project's actor-critic (eqs. 2-12, the config's
    ``learner``) as the policy, drawing its exploration from ``env.np_random`` and reporting its
    state each step; returns the run's summary. With the same config and seed this is the run
    ``snakecpg train`` makes, and its metrics.csv is byte-identical (tests/test_env.py)."""
    obs, info = env.reset(seed=seed)
    cfg = env.config
    agent = ActorCritic(cfg.learner, env.np_random, dt_s=cfg.system.control_interval_s)
    features = info["features"]
    while True:
        actor_active = info["t_s"] >= cfg.learner.actor_warmup_s
        drives = agent.act(features)
        value = agent.value
        obs, reward, terminated, truncated, info = env.step(np.array(drives))
        if terminated:
            break
        delta = agent.learn(reward, info["interval_features"], actor_active=actor_active)
        env.record_learner(delta, value, agent.weights)
        features = info["features"]
        if truncated:
            break
    return env.end_episode()


register_env()
