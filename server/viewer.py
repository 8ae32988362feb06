"""The 3D view: a viser server showing the live run, as the worker's :class:`~server.publisher.Publisher`.

It wires :class:`~server.scene.SnakeScene` (the shared scene) and :class:`~server.panel.ViewPanel`
(per-browser view options) to one viser server. Every method runs in the worker thread.
"""

from __future__ import annotations

import numpy as np
import viser

from learning.config import ExperimentConfig
from server.frames import Frame
from server.history import TrailBuffer
from server.panel import ViewPanel
from server.scene import SnakeScene
from server.status import Status


class ViserViewer:
    """Shows the worker's frames and trail on ``server``; counts the browsers watching."""

    def __init__(self, server: viser.ViserServer, base_config: ExperimentConfig) -> None:
        self.server = server
        self.scene = SnakeScene(server, base_config.system.model, base_config.system.cpg.n_segments)
        self.panel = ViewPanel(server)

    @property
    def n_clients(self) -> int:
        return self.panel.n_clients

    def run_started(self, status: Status) -> None:
        self.scene.clear_trail()

    def frame(self, frame: Frame) -> None:
        self.scene.frame(frame)
        self.panel.follow(np.array([*frame.centroid_xy, 0.0]))

    def trail(self, trail: TrailBuffer) -> None:
        self.scene.trail(trail)
