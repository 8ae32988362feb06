"""viser's side panel: only this browser's view options, so the 3D view keeps its room.

The status, the controls and the curves live on the dashboard page (``web/``), one home each. The
panel floats small in the view's corner and holds, per browser (``client.gui``): whether the camera
follows the snake, and a button that puts the camera back. The following itself happens here too,
called from the worker thread with each frame.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

CAMERA_OFFSET = np.array([-0.7, -1.1, 0.8])
"""Where a following camera starts, relative to the snake's centroid (m)."""
PANEL_WIDTH_PX = 230


@dataclass
class _ClientView:
    client: viser.ClientHandle
    follow: Any
    placed: bool = False


class ViewPanel:
    """Per-browser view options on ``server``'s panel, and the cameras that follow the snake."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._views: dict[int, _ClientView] = {}
        self._lock = threading.Lock()
        gui = server.gui
        gui.configure_theme(show_share_button=False, show_logo=False, brand_color=(40, 110, 220))
        gui.main_panel.float(x=12, y=12, width=PANEL_WIDTH_PX)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        with client.gui.add_folder("View (this browser)"):
            follow = client.gui.add_checkbox(
                "Follow the snake", True, hint="move this browser's camera with the snake"
            )
            reset = client.gui.add_button("Reset camera", hint="back to the starting angle and distance")
        view = _ClientView(client=client, follow=follow)

        @reset.on_click
        def _(_event: viser.GuiEvent) -> None:
            view.placed = False

        with self._lock:
            self._views[client.client_id] = view

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._views.pop(client.client_id, None)

    @property
    def n_clients(self) -> int:
        """Browsers connected now."""
        with self._lock:
            return len(self._views)

    def follow(self, centroid: np.ndarray) -> None:
        """Keep following cameras on the snake, at the distance and angle each browser chose."""
        with self._lock:
            views = list(self._views.values())
        for view in views:
            try:
                if view.placed and not view.follow.value:
                    continue
                camera = view.client.camera
                try:
                    offset = camera.position - camera.look_at
                except AssertionError:
                    continue  # the browser has not reported its camera yet
                if not view.placed:
                    offset = CAMERA_OFFSET
                    view.placed = True
                # Absolute, not incremental: the browser's own camera reports arrive late, and adding
                # increments to a stale position would let the camera fall behind.
                camera.position = centroid + offset
                camera.look_at = centroid
            except Exception:  # a browser that just left
                continue
