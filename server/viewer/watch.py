"""A live 3D view of a Gymnasium episode: :class:`LiveView` wraps a
:class:`~snakecpg.learning.env.CPGSnakeEnv` (or a wrapper of one) and draws its snake, target and
floor patches on a viser server of its own after every reset and step, in the dashboard's scene
(:class:`~snakecpg.server.viewer.scene.SnakeScene`, :class:`~snakecpg.server.viewer.floor.FloorPatches`).

    env = LiveView(gymnasium.make("snakecpg/CPGSnake-v0"), port=8080, speed=1.0)

then open http://127.0.0.1:8080. ``speed``: sim seconds per wall second to pace the steps at (the
episode then takes its sim time divided by ``speed``); None (default): as fast as the policy steps.
``every``: draw every this many steps. The server binds to 127.0.0.1 unless ``host`` says otherwise,
and stops with :meth:`LiveView.close`. Needs the ``gym`` extra (docs/gym.md#a-live-3d-view).
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import viser

from snakecpg.learning.env import CPGSnakeEnv
from snakecpg.server.live.frames import make_frame
from snakecpg.server.viewer.floor import FloorPatches
from snakecpg.server.viewer.scene import SnakeScene


class LiveView(gym.Wrapper):
    """The wrapped environment, drawn on a viser server after each reset and step (see the module)."""

    def __init__(
        self,
        env: gym.Env,
        port: int = 8080,
        host: str = "127.0.0.1",
        speed: float | None = None,
        every: int = 1,
    ) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if not isinstance(inner, CPGSnakeEnv):
            raise TypeError(f"LiveView draws a CPGSnakeEnv, not {type(inner).__name__}")
        if speed is not None and not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
            raise ValueError(
                f"speed: a positive number of sim seconds per wall second, or None; not {speed!r}"
            )
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every: a whole number of steps >= 1, not {every!r}")
        self.speed = speed
        self.every = every
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        model = inner.base_config.system
        self.scene = SnakeScene(self.server, model.model, model.cpg.n_segments)
        self.floor = FloorPatches(self.server)
        self.frames = 0
        """How many poses were drawn."""
        self._steps = 0
        self._due = 0.0

    def reset(self, **kwargs: Any):
        reply = self.env.reset(**kwargs)
        self._steps = 0
        self._due = time.perf_counter()
        self._draw()
        return reply

    def step(self, action):
        reply = self.env.step(action)
        self._steps += 1
        if self._steps % self.every == 0 or reply[2] or reply[3]:
            self._draw()
        if self.speed is not None:
            self._due += self.env.unwrapped.plant.dt_s / self.speed
            wait = self._due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                self._due = time.perf_counter()  # behind: no catching up in a burst
        return reply

    def _draw(self) -> None:
        plant = self.env.unwrapped.plant
        model = plant.cfg.system.model
        frame = make_frame(
            plant.run_id, plant.sim_time_s, plant.pose(), model, plant.target_deg, plant.friction
        )
        self.scene.frame(frame)
        self.floor.show(plant.floor.snapshot())
        self.frames += 1

    def close(self) -> None:
        try:
            self.env.close()
        finally:
            self.server.stop()
