"""A receive-only viser viewer: a websocket client that gets everything a browser gets and renders
nothing. The benchmarks, the long-run check and the tests use it to measure what the 3D view costs
the server apart from a browser's rendering, and to read what the view was sent.

viser 1.1's wire format (read from its client, checked against the frames a browser receives): each
websocket frame is ``[u64 raw size][u64 zstd size][zstd(msgpack {"messages": [...]})]``.
"""

from __future__ import annotations

import threading
import time
from typing import Any

VISER_SUBPROTOCOL = "viser-v1.1.1"


def decode_viser_frame(payload: bytes) -> list[dict]:
    """The messages in one viser 1.1 websocket frame."""
    import msgspec
    import zstandard

    raw_size = int.from_bytes(payload[0:8], "little")
    comp_size = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + comp_size], max_output_size=raw_size)
    return msgspec.msgpack.decode(inner).get("messages", [])


def is_link_pose(message: dict, own: bool | None = None) -> bool:
    """Whether ``message`` moves the snake's links (a new pose). ``own`` True: only in this client's
    own scene (a timeline view; viser stamps the owner), False: only in the shared scene."""
    if own is not None and bool(message.get("owner")) != own:
        return False
    return (
        message.get("type") == "SceneNodeUpdateMessage"
        and message.get("name") == "/snake/links"
        and "batched_positions" in (message.get("updates") or {})
    )


def camera_message() -> bytes:
    """A browser's camera report (viser's client -> server messages are plain msgpack)."""
    import msgspec

    return msgspec.msgpack.encode(
        {
            "type": "ViewerCameraMessage",
            "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": [-0.7, -1.1, 0.8],
            "fov": 1.0,
            "near": 0.01,
            "far": 100.0,
            "image_height": 600,
            "image_width": 800,
            "look_at": [0.0, 0.0, 0.0],
            "up_direction": [0.0, 0.0, 1.0],
        }
    )


class ReceiveOnlyViewer:
    """Connects to the viser server on ``port`` in a thread and receives until :meth:`close`.

    ``path`` is the websocket path (``/view/<key>`` for a timeline view, :mod:`snakecpg.server.viewer.views`).
    ``frames`` counts the websocket frames received and ``times`` holds when (perf_counter); with
    ``keep=True`` they are kept in ``received`` as (time, payload). A failure is kept in ``error``.
    A context manager.
    """

    def __init__(
        self, port: int, host: str = "127.0.0.1", keep: bool = False, path: str = "", camera: bool = False
    ) -> None:
        self.url = f"ws://{host}:{port}{path}"
        self.keep = keep
        self.camera = camera
        """Send one camera report after connecting, as a browser does: viser counts a client as
        connected (its connect callbacks run, it gets a ClientHandle) only from its first one."""
        self.frames = 0
        self.times: list[float] = []
        self.received: list[tuple[float, bytes]] = []
        self.error: BaseException | None = None
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viewer-probe", daemon=True)

    def start(self, timeout_s: float = 10.0) -> ReceiveOnlyViewer:
        """Start receiving; wait until connected (raises the connection's error, or TimeoutError)."""
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.connected.wait(0.05):
            if self.error is not None:
                raise self.error
            if time.monotonic() > deadline:
                raise TimeoutError(f"no connection to {self.url}")
        return self

    def _run(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(self.url, subprotocols=[VISER_SUBPROTOCOL], max_size=None) as ws:
                if self.camera:
                    ws.send(camera_message())
                self.connected.set()
                while not self._stop.is_set():
                    try:
                        payload = ws.recv(timeout=0.5)
                    except TimeoutError:
                        continue
                    now = time.perf_counter()
                    self.frames += 1
                    self.times.append(now)
                    if self.keep:
                        self.received.append((now, payload))
        except BaseException as exc:  # noqa: BLE001 - kept for the caller to see
            if not self._stop.is_set():
                self.error = exc

    def max_gap_s(self, since: float = 0.0, until: float | None = None) -> float:
        """The longest wait between two frames (or from ``since`` to the first, and from the last
        to ``until``) within [since, until]; ``until`` defaults to now."""
        until = time.perf_counter() if until is None else until
        marks = [since, *(t for t in list(self.times) if since <= t <= until), until]
        return max(b - a for a, b in zip(marks, marks[1:], strict=False))

    def messages(self) -> list[dict[str, Any]]:
        """Every message received so far (needs ``keep=True``), decoded."""
        out: list[dict[str, Any]] = []
        for _, payload in list(self.received):
            if isinstance(payload, bytes):
                out.extend(decode_viser_frame(payload))
        return out

    def close(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def __enter__(self) -> ReceiveOnlyViewer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
