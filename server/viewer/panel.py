"""viser's side panel: only this browser's view options, so the 3D view keeps its room.

The status, the controls and the curves live on the dashboard page (``web/``), one home each. The
panel floats in the view's top-right corner (viser's own notices show top left), collapsed to its
title bar until clicked (so it hides almost none of the view), and holds, per browser
(``client.gui``): whether the camera follows the snake, and a button that puts the camera back. The
following itself happens here too, called from the worker thread with each frame.

Each browser's viser view is told apart by the view key in its websocket path
(``/view/<key>``, :mod:`snakecpg.server.viewer.views`): the page makes one per tab, and ``PUT
/api/views/<key>`` sets what that view shows.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from snakecpg.server.viewer.views import ViewRegistry, view_key_from_path

CAMERA_OFFSET = np.array([-0.7, -1.1, 0.8])
"""Where a following camera starts, relative to the snake's centroid (m)."""
PANEL_WIDTH_PX = 230


@dataclass
class ClientView:
    """One connected browser's view."""

    client: viser.ClientHandle
    follow: Any
    key: str | None = None
    """The view key of its websocket path, if it came with one."""
    placed: bool = False


def websocket_path(server: viser.ViserServer, client_id: int) -> str | None:
    """The request path of a viser client's websocket. viser 1.1 keeps the connection (whose
    ``request.path`` it is) in its websocket server's table of live connections; the project pins
    viser, and ``tests/test_server_timeline.py`` checks that this still finds the path."""
    try:
        connection = server._websock_server._live_connections[client_id]
        return str(connection.request.path)
    except (AttributeError, KeyError, TypeError):
        return None


class ViewPanel:
    """Per-browser view options on ``server``'s panel, and the cameras that follow the snake."""

    def __init__(self, server: viser.ViserServer, views: ViewRegistry | None = None) -> None:
        self.server = server
        self.registry = views if views is not None else ViewRegistry()
        self._views: dict[int, ClientView] = {}
        self._lock = threading.Lock()
        gui = server.gui
        gui.configure_theme(show_share_button=False, show_logo=False, brand_color=(40, 110, 220))
        gui.main_panel.float(x=-12, y=12, width=PANEL_WIDTH_PX)  # top right: viser's notices go top left
        gui.main_panel.minimize()  # collapsed to its title bar: the 3D view stays clear until asked
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        with client.gui.add_folder("View (this browser)"):
            follow = client.gui.add_checkbox(
                "Follow the snake", True, hint="move this browser's camera with the snake"
            )
            reset = client.gui.add_button("Reset camera", hint="back to the starting angle and distance")
        key = view_key_from_path(websocket_path(self.server, client.client_id))
        view = ClientView(client=client, follow=follow, key=key)

        @reset.on_click
        def _(_event: viser.GuiEvent) -> None:
            view.placed = False

        with self._lock:
            self._views[client.client_id] = view
        if view.key is not None:
            self.registry.attach(view.key)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            view = self._views.pop(client.client_id, None)
        if view is not None and view.key is not None:
            self.registry.detach(view.key)

    def views(self) -> list[ClientView]:
        """The browsers connected now."""
        with self._lock:
            return list(self._views.values())

    @property
    def n_clients(self) -> int:
        """Browsers connected now."""
        with self._lock:
            return len(self._views)

    def follow(self, centroid: np.ndarray, skip: set[int] | None = None) -> None:
        """Keep following cameras on the snake, at the distance and angle each browser chose (but
        not those of the browsers in ``skip``, by client id: they show a timeline of their own)."""
        for view in self.views():
            if skip and view.client.client_id in skip:
                continue
            self.follow_one(view, centroid)

    def follow_one(self, view: ClientView, centroid: np.ndarray) -> None:
        """Keep one browser's camera on ``centroid`` if it follows the snake."""
        try:
            if view.placed and not view.follow.value:
                return
            camera = view.client.camera
            try:
                offset = camera.position - camera.look_at
            except AssertionError:
                return  # the browser has not reported its camera yet
            if not view.placed:
                offset = CAMERA_OFFSET
                view.placed = True
            # Absolute, not incremental: the browser's own camera reports arrive late, and adding
            # increments to a stale position would let the camera fall behind.
            camera.position = centroid + offset
            camera.look_at = centroid
        except Exception:  # a browser that just left
            return
