"""Placing a floor patch by clicking the floor in the 3D view, on a server without a token.

viser has no login, so on a server with a token none of this is set up (:func:`snakecpg.server.app.create_app`
never hands the viewer the worker's ``submit``) and ``PUT /api/views/<key>/placing`` answers 403:
there the floor changes only through the page's authenticated API.

Without a token, a browser's Floor card turns clicking on with ``PUT /api/views/<key>/placing``
(the patch's shape, size, angle and friction: the card's form). While that browser's view shows the
live run, :class:`ClickPlacer` listens for clicks in it (viser's per-client ``scene.on_click``, so
no other browser's clicks do anything); a click asks the worker to add that patch centred where the
click's ray meets the floor, with the same command ``POST /api/floor/patches`` sends
(:class:`~snakecpg.server.live.commands.ChangeFloor`, source "viewer click", so it is logged and replays
like any change). The answer, or why nothing was placed, shows as a notification in that view.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future

import viser

from snakecpg.server.live.commands import ChangeFloor
from snakecpg.server.viewer.panel import ClientView
from snakecpg.server.viewer.views import ViewRegistry
from snakecpg.sim.floor import MAX_PATCH_CENTRE_M, Patch

log = logging.getLogger("snakecpg.server")

CLICK_SOURCE = "viewer click"
"""The ``source`` of a change placed by a click (events.jsonl)."""
NOTE_S = 4.0
"""How long a click's notification stays in the view (s)."""


def floor_point(ray_origin: Sequence[float], ray_direction: Sequence[float]) -> tuple[float, float] | None:
    """Where a click's ray (origin in m, direction; world frame, +z up) meets the floor z = 0: (x, y)
    in m, rounded to the millimetre. None unless the ray is finite, starts above the floor, points
    down at it, and meets it within a patch centre's limits (|x|, |y| <= MAX_PATCH_CENTRE_M)."""
    try:
        ox, oy, oz = (float(v) for v in ray_origin)
        dx, dy, dz = (float(v) for v in ray_direction)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(v) for v in (ox, oy, oz, dx, dy, dz)):
        return None
    if oz <= 0.0 or dz >= 0.0:
        return None
    s = -oz / dz
    x, y = ox + s * dx, oy + s * dy
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    if abs(x) > MAX_PATCH_CENTRE_M or abs(y) > MAX_PATCH_CENTRE_M:
        return None
    return round(x, 3) + 0.0, round(y, 3) + 0.0  # + 0.0: no "-0.0" in the patch list


class ClickPlacer:
    """Listens for clicks on the floor in the views that asked for it (see the module docstring) and
    sends each one's patch to the worker through ``submit`` (``TrainingWorker.submit``)."""

    def __init__(self, views: ViewRegistry, submit: Callable[[ChangeFloor], Future]) -> None:
        self.views = views
        self.submit = submit
        self._armed: dict[int, Callable[[viser.SceneClickEvent], None]] = {}
        self._lock = threading.Lock()
        self.placed = 0
        """Clicks that were sent to the worker so far."""

    def armed(self, client_id: int) -> bool:
        """Whether clicks in this browser's view place patches now."""
        with self._lock:
            return client_id in self._armed

    def sync(self, view: ClientView, live: bool) -> None:
        """Listen for clicks in ``view`` if its browser asked for placing and it shows the live run
        (``live``); stop listening otherwise. Called with every viewer tick."""
        key = view.key
        want = live and key is not None and self.views.placing(key) is not None
        client_id = view.client.client_id
        with self._lock:
            callback = self._armed.get(client_id)
            if want and callback is None:
                assert key is not None

                def callback(event: viser.SceneClickEvent, key: str = key) -> None:
                    self.click(key, event.client, event.ray_origin, event.ray_direction)

                view.client.scene.on_click()(callback)
                self._armed[client_id] = callback
            elif not want and callback is not None:
                del self._armed[client_id]
                view.client.scene.remove_click_callback(callback)

    def forget_all_but(self, client_ids: set[int]) -> None:
        """Forget the browsers not in ``client_ids``: they left (their callbacks went with them)."""
        with self._lock:
            for client_id in [c for c in self._armed if c not in client_ids]:
                del self._armed[client_id]

    def click(
        self,
        key: str,
        client: viser.ClientHandle | None,
        ray_origin: Sequence[float],
        ray_direction: Sequence[float],
    ) -> ChangeFloor | None:
        """One click in view ``key``: the command sent to the worker, or None if nothing was placed
        (placing is off, the view shows another run, or the ray misses the floor)."""
        template = self.views.placing(key)
        if template is None or not self.views.get(key).live:
            return None
        point = floor_point(ray_origin, ray_direction)
        if point is None:
            self._note(client, "Nothing placed", "Click on the floor (below the horizon).", bad=True)
            return None
        try:
            patch = Patch(**{**template, "x_m": point[0], "y_m": point[1]})
        except (TypeError, ValueError) as exc:
            self._note(client, "Nothing placed", str(exc), bad=True)
            return None
        command = ChangeFloor("add", patch=patch, source=CLICK_SOURCE)
        future = self.submit(command)
        self.placed += 1
        future.add_done_callback(lambda f: self._answered(client, point, f))
        return command

    def _answered(
        self, client: viser.ClientHandle | None, point: tuple[float, float], future: Future
    ) -> None:
        exc = future.exception()
        if exc is not None:
            self._note(client, "Nothing placed", str(exc), bad=True)
            return
        reply = future.result()
        when = "when the run resumes" if reply.get("pending") else f"from t = {reply['applies_at_s']:.1f} s"
        body = f"Patch {reply['id']} at x = {point[0]:g} m, y = {point[1]:g} m, {when}."
        self._note(client, "Patch placed", body, bad=False)

    @staticmethod
    def _note(client: viser.ClientHandle | None, title: str, body: str, bad: bool) -> None:
        if client is None:
            return
        try:
            colour = "red" if bad else "green"
            client.add_notification(title, body, auto_close_seconds=NOTE_S, color=colour)
        except Exception:  # a browser that just left
            log.debug("could not notify a viewer", exc_info=True)
