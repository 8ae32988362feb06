"""The viser view: the snake in its true poses, its CPG activity, curves, status and controls.

Shared by every browser (``server.scene`` / ``server.gui``, replayed to late joiners and reconnecting
browsers, so they see the current state at once): the scene, the status panel, the curves and the
controls, which act on the one shared run. Per browser (``client.gui`` / ``client.camera``): whether
the camera follows the snake, and the camera itself.

Every method of :class:`ViserDashboard` that the worker calls runs in the worker thread. GUI callbacks
run on viser's thread pool: they only validate and put a command on the worker's queue.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from learning.config import MAX_FRICTION, ExperimentConfig
from server.commands import Command, NewRun, Pause, Resume, SetFriction, SetSpeed
from server.history import DownsampledHistory, TrailBuffer
from server.worker import CURVE_COLUMNS, Frame
from sim.model import SnakeModelConfig

log = logging.getLogger("snakecpg.server")

GRID_SIZE_M = 8.0
"""Side of the floor grid square, which moves with the snake in whole sections."""
GRID_SECTION_M = 1.0
MN_BAR_OFFSET_M = 0.05
"""Distance of the motoneuron bars from the body axis (outside the wheels)."""
MN_BAR_HEIGHT_M = 0.06
"""Bar height for an MN output of 1."""
TARGET_ARROW_M = 0.6
CAMERA_OFFSET = np.array([-0.7, -1.1, 0.8])
"""Where a following camera starts, relative to the snake's centroid (m)."""

LINK_RGB = (214, 124, 44)
HEAD_RGB = (190, 40, 40)
WHEEL_RGB = (45, 45, 50)
LEFT_RGB = np.array([200, 40, 120])
RIGHT_RGB = np.array([20, 150, 160])
TARGET_RGB = (40, 160, 70)
FRICTION_STOPS = ((-1.0, (235, 120, 30)), (0.0, (40, 110, 220)), (1.0, (150, 60, 190)))
"""Trail colour by log10(friction): orange at 0.1 and below, blue at 1, purple at 10."""


def friction_rgb(mu: np.ndarray | float) -> np.ndarray:
    """Trail colours (n, 3) uint8 for friction values ``mu`` (piecewise linear in log10 mu)."""
    x = np.log10(np.clip(np.atleast_1d(np.asarray(mu, dtype=float)), 1e-3, None))
    xs = [s[0] for s in FRICTION_STOPS]
    out = np.stack([np.interp(x, xs, [s[1][c] for s in FRICTION_STOPS]) for c in range(3)], axis=1)
    return out.astype(np.uint8)


# ---------------------------------------------------------------------- meshes
def capsule_mesh(length: float, radius: float, n_around: int = 16, n_cap: int = 5) -> tuple:
    """A capsule from x = -length to x = 0 (a link in its body frame): vertices (V, 3), faces (F, 3)."""
    rings = []
    # Rings from the rear pole (x = -length - radius) to the front pole (x = radius).
    for i in range(n_cap + 1):
        a = math.pi / 2 * (1 - i / n_cap)
        rings.append((-length - radius * math.sin(a), radius * math.cos(a)))
    for i in range(n_cap + 1):
        a = math.pi / 2 * i / n_cap
        rings.append((radius * math.sin(a), radius * math.cos(a)))
    theta = np.linspace(0, 2 * math.pi, n_around, endpoint=False)
    verts = []
    for x, r in rings:
        for t in theta:
            verts.append((x, r * math.cos(t), r * math.sin(t)))
    faces = []
    n = n_around
    for ring in range(len(rings) - 1):
        for j in range(n):
            a = ring * n + j
            b = ring * n + (j + 1) % n
            c = (ring + 1) * n + j
            d = (ring + 1) * n + (j + 1) % n
            faces.append((a, c, b))
            faces.append((b, c, d))
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def wheel_mesh(radius: float, width: float, n_sides: int = 10) -> tuple:
    """A wheel: a prism with ``n_sides`` sides about the y axis (few sides, so its spin shows)."""
    theta = np.linspace(0, 2 * math.pi, n_sides, endpoint=False)
    verts = [(0.0, -width / 2, 0.0), (0.0, width / 2, 0.0)]
    for y in (-width / 2, width / 2):
        for t in theta:
            verts.append((radius * math.cos(t), y, radius * math.sin(t)))
    faces = []
    for j in range(n_sides):
        k = (j + 1) % n_sides
        a, b = 2 + j, 2 + k
        c, d = 2 + n_sides + j, 2 + n_sides + k
        faces.append((0, a, b))
        faces.append((1, d, c))
        faces.append((a, c, b))
        faces.append((b, c, d))
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def bar_mesh() -> tuple:
    """A unit box standing on the floor: x, y in [-0.5, 0.5], z in [0, 1]."""
    verts = np.array(
        [(x, y, z) for z in (0.0, 1.0) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], dtype=np.float32
    )
    faces = np.array(
        [
            (0, 2, 1), (1, 2, 3),  # bottom
            (4, 5, 6), (5, 7, 6),  # top
            (0, 1, 4), (1, 5, 4),  # -y
            (2, 6, 3), (3, 6, 7),  # +y
            (0, 4, 2), (2, 4, 6),  # -x
            (1, 3, 5), (3, 7, 5),  # +x
        ],
        dtype=np.uint32,
    )  # fmt: skip
    return verts, faces


def yaw_wxyz(yaw_rad: float) -> np.ndarray:
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def mn_bar_layout(n_segments: int, model: SnakeModelConfig) -> tuple[np.ndarray, np.ndarray]:
    """For each of the 2 n bars (left bars then right bars): its link index and its offset (x, y) in
    that link's frame. Segment k (head first) sits at arc length (k + 0.5) / n of the body."""
    body = model.n_links * model.link_length_m
    arc = (np.arange(n_segments) + 0.5) / n_segments * body
    link = np.minimum((arc // model.link_length_m).astype(int), model.n_links - 1)
    local_x = -(arc - link * model.link_length_m)
    links = np.concatenate((link, link))
    offsets = np.stack(
        (
            np.concatenate((local_x, local_x)),
            np.concatenate((np.full(n_segments, MN_BAR_OFFSET_M), np.full(n_segments, -MN_BAR_OFFSET_M))),
        ),
        axis=1,
    )
    return links, offsets


def _g(x: float | None) -> str:
    return "?" if x is None else f"{x:g}"


def _fmt_weight(w: float) -> str:
    return f"{w:+.5f}"


# ---------------------------------------------------------------------- per-client state
@dataclass
class _ClientView:
    client: viser.ClientHandle
    follow: Any
    placed: bool = False


class ViserDashboard:
    """Builds the scene and GUI on ``server`` and implements the worker's ``Publisher`` protocol.

    ``submit`` queues a command for the worker; ``make_config`` turns new-run overrides into a
    validated :class:`ExperimentConfig` (raising ``ConfigError``); ``read_only`` leaves the controls
    out (token mode: viser has no way to ask for the token); ``links_base`` is the REST API's URL
    for the download links.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        submit: Callable[[Command], Future],
        make_config: Callable[[dict[str, Any]], ExperimentConfig],
        base_config: ExperimentConfig,
        read_only: bool = False,
        links_base: str = "",
    ) -> None:
        self.server = server
        self.submit = submit
        self.make_config = make_config
        self.read_only = read_only
        self.links_base = links_base.rstrip("/")
        self.model = base_config.system.model
        self.n_segments = base_config.system.cpg.n_segments
        self._views: dict[int, _ClientView] = {}
        self._views_lock = threading.Lock()
        self._trail_nodes: dict[int, Any] = {}
        self._trail_sent: dict[int, int] = {}
        self._frame_count = 0
        self._last_status_md = ""
        self._last_links_md = ""
        self._last_friction: float | None = None
        self._last_state: str | None = None
        self._build_scene(base_config)
        self._build_gui(base_config)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    # ------------------------------------------------------------------ building
    def _build_scene(self, cfg: ExperimentConfig) -> None:
        m = self.model
        scene = self.server.scene
        scene.set_up_direction("+z")
        # Plain lights, no environment map and no shadow maps: with an environment map the browser
        # keeps re-rendering even an idle scene (measured: most of a CPU core where WebGL runs in
        # software), and that CPU is taken from the training loop on the same machine.
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_hemisphere(
            "/lights/sky", sky_color=(255, 255, 255), ground_color=(180, 170, 160), intensity=1.2
        )
        self.grid = scene.add_grid(
            "/floor",
            width=GRID_SIZE_M,
            height=GRID_SIZE_M,
            cell_size=0.1,
            section_size=GRID_SECTION_M,
            cell_color=(215, 215, 215),
            section_color=(150, 150, 150),
            plane_color=(250, 250, 247),
            plane_opacity=1.0,
            shadow_opacity=0.0,
            position=(0.0, 0.0, -0.001),
        )
        # The snake's meshes hang under a frame that moves with the centroid: the big motion is then a
        # plain transform update, which the browser applies at once (like the arrow and the camera),
        # and only the body's shape travels as instance arrays (applied a little later under load).
        self.snake_root = scene.add_frame("/snake", show_axes=False)
        n = m.n_links
        identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 1))
        colors = np.tile(np.array(LINK_RGB, dtype=np.uint8), (n, 1))
        colors[0] = HEAD_RGB
        verts, faces = capsule_mesh(m.link_length_m, m.link_radius_m)
        self.links = scene.add_batched_meshes_simple(
            "/snake/links",
            verts,
            faces,
            batched_wxyzs=identity,
            batched_positions=np.zeros((n, 3)),
            batched_colors=colors,
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        verts, faces = wheel_mesh(m.wheel_radius_m, max(2 * m.wheel_width_m, 0.01))
        self.wheels = scene.add_batched_meshes_simple(
            "/snake/wheels",
            verts,
            faces,
            batched_wxyzs=np.tile(identity[:1], (2 * n, 1)),
            batched_positions=np.zeros((2 * n, 3)),
            batched_colors=WHEEL_RGB,
            flat_shading=True,
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        self._bar_links, self._bar_offsets = mn_bar_layout(self.n_segments, m)
        nb = 2 * self.n_segments
        bar_w = 0.8 * n * m.link_length_m / self.n_segments
        self._bar_width = bar_w
        verts, faces = bar_mesh()
        self.bars = scene.add_batched_meshes_simple(
            "/snake/mn_bars",
            verts,
            faces,
            batched_wxyzs=np.tile(identity[:1], (nb, 1)),
            batched_positions=np.zeros((nb, 3)),
            batched_scales=np.tile(np.array([bar_w, 0.012, 0.001]), (nb, 1)),
            batched_colors=np.zeros((nb, 3), dtype=np.uint8),
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        self.target = scene.add_arrows(
            "/target",
            points=np.array([[[0.0, 0.0, 0.0], [TARGET_ARROW_M, 0.0, 0.0]]]),
            colors=TARGET_RGB,
            shaft_radius=0.008,
            head_radius=0.025,
            head_length=0.08,
            position=(0.0, 0.0, 0.004),
            wxyz=yaw_wxyz(math.radians(cfg.target_heading_deg)),
        )

    def _build_gui(self, cfg: ExperimentConfig) -> None:
        gui = self.server.gui
        gui.configure_theme(show_share_button=False, show_logo=False, brand_color=(40, 110, 220))
        # Docked, the panel takes its own column instead of covering the snake.
        gui.main_panel.dock_right()
        gui.main_panel.set_width(370)
        with gui.add_folder("Status", order=0):
            self.status_md = gui.add_markdown("Starting…")
            self.links_md = gui.add_markdown("")
        tabs = gui.add_tab_group(order=2)
        with tabs.add_tab("Weights"):
            self.weights_plot = gui.add_uplot(
                self._empty(5),
                (
                    {"label": "sim time (s)"},
                    {"label": "w1", "stroke": "#d62728", "width": 1.5},
                    {"label": "w2", "stroke": "#1f77b4", "width": 1.5},
                    {"label": "w3", "stroke": "#2ca02c", "width": 1.5},
                    {"label": "μ", "stroke": "#888888", "width": 1, "dash": [4, 3], "scale": "mu"},
                ),
                title="Actor weights (×10⁻³); friction μ dashed, right axis",
                scales={
                    "x": {"time": False},
                    # Weights start at exactly 0: a soft range keeps the axis sensible until they move.
                    "y": {"range": {"min": {"soft": -1.0, "mode": 1}, "max": {"soft": 1.0, "mode": 1}}},
                    "mu": {"distr": 3, "range": [0.05, 12]},
                },
                axes=({}, {}, {"scale": "mu", "side": 1, "grid": {"show": False}}),
                aspect=1.5,
            )
        with tabs.add_tab("Reward"):
            self.reward_plot = gui.add_uplot(
                self._empty(3),
                (
                    {"label": "sim time (s)"},
                    {"label": "reward", "stroke": "#9467bd", "width": 1},
                    {"label": "TD error", "stroke": "#ff7f0e", "width": 1},
                ),
                title="Reward (eq. 9) and TD error (eq. 2)",
                scales={"x": {"time": False}},
                aspect=1.5,
            )
        with tabs.add_tab("Heading"):
            self.heading_plot = gui.add_uplot(
                self._empty(3),
                (
                    {"label": "sim time (s)"},
                    {"label": "heading (°)", "stroke": "#1f77b4", "width": 1.2},
                    {"label": "target (°)", "stroke": "#2ca02c", "width": 1.2, "dash": [5, 4]},
                ),
                title="Body heading and target direction (°)",
                scales={"x": {"time": False}},
                aspect=1.5,
            )
        with tabs.add_tab("CPG"):
            self.mn_plot = gui.add_uplot(
                (
                    np.arange(1, self.n_segments + 1, dtype=float),
                    np.zeros(self.n_segments),
                    np.zeros(self.n_segments),
                ),
                (
                    {"label": "segment"},
                    {"label": "MN left", "stroke": "#c82878", "width": 1.5},
                    {"label": "MN right", "stroke": "#14969f", "width": 1.5},
                ),
                title="Motoneuron output along the body (segment 1 = head)",
                scales={"x": {"time": False}, "y": {"range": [0, 1]}},
                aspect=2.0,
            )
            self.features_plot = gui.add_uplot(
                self._empty(3),
                (
                    {"label": "sim time (s)"},
                    {"label": "s3", "stroke": "#8c564b", "width": 1},
                    {"label": "s4", "stroke": "#e377c2", "width": 1},
                ),
                title="Features s3, s4 (eqs. 15-16)",
                scales={"x": {"time": False}},
                aspect=2.0,
            )
        if self.read_only:
            with gui.add_folder("Controls", order=3):
                gui.add_markdown(
                    "This server needs an access token to change anything: use the dashboard page's "
                    "controls (it asks for the token). This view is read-only."
                )
        else:
            self._build_controls(cfg)
        with gui.add_folder("Legend", order=5):
            gui.add_markdown(
                "* **Red** capsule: the head. **Green arrow**: the target direction.\n"
                "* Bars beside the body: motoneuron output of the 100 CPG segments, "
                "**left magenta, right teal** (taller = more active).\n"
                "* Trail: the head's path, coloured by friction: **orange μ ≤ 0.1**, **blue μ = 1**, "
                "purple μ = 10.\n"
                "* Floor grid: 10 cm cells, 1 m sections."
            )

    def _build_controls(self, cfg: ExperimentConfig) -> None:
        gui = self.server.gui
        with gui.add_folder("Controls", order=3):
            self.friction_in = gui.add_number(
                "Friction μ", cfg.friction_schedule[0][1], min=0.01, max=MAX_FRICTION, step=0.01,
                hint=f"wheel-floor friction, 0 < μ ≤ {MAX_FRICTION:g}; applied at the next control step",
            )  # fmt: skip
            apply = gui.add_button("Apply friction")
            presets = gui.add_button_group("Presets", ("μ = 1.0", "μ = 0.1"))
            run = gui.add_button_group("Run", ("Pause", "Resume"))
            speed = gui.add_button_group("Speed", ("x1", "x10", "max"))
        with gui.add_folder("New run", order=4, expand_by_default=False):
            seed = gui.add_number("Seed", cfg.seed, min=0, step=1)
            duration = gui.add_number("Duration (s)", cfg.duration_s, min=0.1, step=10.0)
            start = gui.add_button("Start new run", hint="ends the current run (its logs are kept)")

        @apply.on_click
        def _(event: viser.GuiEvent) -> None:
            self._friction(event, self.friction_in.value)

        @presets.on_click
        def _(event: viser.GuiEvent) -> None:
            self._friction(event, 1.0 if presets.value == "μ = 1.0" else 0.1)

        @run.on_click
        def _(event: viser.GuiEvent) -> None:
            self._send(event, Pause() if run.value == "Pause" else Resume())

        @speed.on_click
        def _(event: viser.GuiEvent) -> None:
            factor = {"x1": 1.0, "x10": 10.0, "max": None}[speed.value]
            self._send(event, SetSpeed(factor))

        @start.on_click
        def _(event: viser.GuiEvent) -> None:
            try:
                config = self.make_config({"seed": int(seed.value), "duration_s": float(duration.value)})
            except ValueError as exc:
                self._notify(event, "Cannot start the run", str(exc))
                return
            self._send(event, NewRun(config))

    @staticmethod
    def _empty(n: int) -> tuple[np.ndarray, ...]:
        return tuple(np.zeros(0) for _ in range(n))

    # ------------------------------------------------------------------ GUI callbacks
    def _friction(self, event: viser.GuiEvent, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and 0 < value <= MAX_FRICTION):
            self._notify(event, "Friction not changed", f"μ must be in (0, {MAX_FRICTION:g}], got {value:g}")
            return
        self._send(event, SetFriction(value, source="viser"))

    def _send(self, event: viser.GuiEvent, command: Command) -> None:
        future = self.submit(command)

        def done(f: Future) -> None:
            exc = f.exception()
            if exc is not None:
                self._notify(event, "Not done", str(exc))

        future.add_done_callback(done)

    @staticmethod
    def _notify(event: viser.GuiEvent, title: str, body: str) -> None:
        if event.client is not None:
            try:
                event.client.add_notification(title, body, auto_close_seconds=6.0, color="red")
            except Exception:  # the browser may have gone
                pass

    # ------------------------------------------------------------------ clients
    def _on_connect(self, client: viser.ClientHandle) -> None:
        with client.gui.add_folder("View (this browser)", order=1):
            follow = client.gui.add_checkbox(
                "Follow the snake", True, hint="move this browser's camera with the snake"
            )
            reset = client.gui.add_button("Reset camera")
        view = _ClientView(client=client, follow=follow)

        @reset.on_click
        def _(_event: viser.GuiEvent) -> None:
            view.placed = False

        with self._views_lock:
            self._views[client.client_id] = view

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._views_lock:
            self._views.pop(client.client_id, None)

    @property
    def n_clients(self) -> int:
        with self._views_lock:
            return len(self._views)

    # ------------------------------------------------------------------ Publisher
    def run_started(self, status: dict[str, Any]) -> None:
        for node in self._trail_nodes.values():
            node.remove()
        self._trail_nodes.clear()
        self._trail_sent.clear()
        self.status(status)
        empty5, empty3 = self._empty(5), self._empty(3)
        self.weights_plot.data = empty5
        self.reward_plot.data = empty3
        self.heading_plot.data = empty3
        self.features_plot.data = empty3

    def frame(self, frame: Frame) -> None:
        m = self.model
        n = m.n_links
        pos = frame.positions
        wxyz = frame.wxyzs
        cx, cy = frame.centroid_xy
        grid_xy = (round(cx / GRID_SECTION_M) * GRID_SECTION_M, round(cy / GRID_SECTION_M) * GRID_SECTION_M)
        self._frame_count += 1
        origin = np.array([cx, cy, 0.0])
        local = pos - origin
        bars = None
        if self._frame_count % 2 == 0:  # the bars at half the pose rate: they are 200 instances
            bars = self._bar_state(local[:n], wxyz[:n], frame.motoneurons)
        with self.server.atomic():
            self.snake_root.position = origin
            self.links.batched_positions = local[:n]
            self.links.batched_wxyzs = wxyz[:n]
            self.wheels.batched_positions = local[n:]
            self.wheels.batched_wxyzs = wxyz[n:]
            if bars is not None:
                self.bars.batched_positions, self.bars.batched_wxyzs = bars[0], bars[1]
                self.bars.batched_scales, self.bars.batched_colors = bars[2], bars[3]
            self.target.position = (cx, cy, 0.004)
            self.target.wxyz = yaw_wxyz(frame.target_rad)
            self.grid.position = (grid_xy[0], grid_xy[1], -0.001)
        self._follow(np.array([cx, cy, 0.0]))

    def _bar_state(self, link_pos: np.ndarray, link_wxyz: np.ndarray, mn: np.ndarray) -> tuple:
        w, z = link_wxyz[:, 0], link_wxyz[:, 3]
        yaw = 2 * np.arctan2(z, w)
        yaw_b = yaw[self._bar_links]
        c, s = np.cos(yaw_b), np.sin(yaw_b)
        ox, oy = self._bar_offsets[:, 0], self._bar_offsets[:, 1]
        base = link_pos[self._bar_links]
        positions = np.stack(
            (base[:, 0] + c * ox - s * oy, base[:, 1] + s * ox + c * oy, np.zeros_like(c)), axis=1
        )
        wxyzs = np.stack((np.cos(yaw_b / 2), np.zeros_like(c), np.zeros_like(c), np.sin(yaw_b / 2)), axis=1)
        values = np.clip(np.concatenate((mn[:, 0], mn[:, 1])), 0.0, 1.5)
        nb = len(values)
        scales = np.empty((nb, 3))
        scales[:, 0] = self._bar_width
        scales[:, 1] = 0.012
        scales[:, 2] = 0.002 + MN_BAR_HEIGHT_M * values
        k = self.n_segments
        shade = (0.25 + 0.75 * np.clip(values, 0, 1))[:, None]
        base_rgb = np.concatenate((np.tile(LEFT_RGB, (k, 1)), np.tile(RIGHT_RGB, (k, 1))))
        colors = (255 - shade * (255 - base_rgb)).astype(np.uint8)
        return positions, wxyzs, scales, colors

    def _follow(self, centroid: np.ndarray) -> None:
        """Keep following cameras on the snake, at the distance and angle each browser chose."""
        with self._views_lock:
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

    def status(self, status: dict[str, Any]) -> None:
        md = self._status_markdown(status)
        if md != self._last_status_md:
            self._last_status_md = md
            self.status_md.content = md
        links = self._links_markdown(status.get("run_id"))
        if links != self._last_links_md:
            self._last_links_md = links
            self.links_md.content = links
        friction = status.get("friction")
        if not self.read_only and friction is not None and friction != self._last_friction:
            self._last_friction = friction
            # friction_in has no on_update callback, so this assignment triggers nothing.
            self.friction_in.value = round(float(friction), 4)

    def _status_markdown(self, st: dict[str, Any]) -> str:
        if st.get("run_id") is None:
            state = st.get("state", "idle")
            text = "No run yet." if state == "idle" else "Starting the run…"
            if st.get("error"):
                text += f"\n\n**Error:** {st['error']}"
            return text
        duration = st.get("duration_s")
        friction = st.get("friction")
        target = st.get("target_heading_deg")
        lines = [
            f"**Run** `{st['run_id']}` (seed {st.get('seed')})",
            f"**State** {str(st.get('state', '?')).upper()} · speed **{st.get('speed', '?')}** · "
            f"real-time ×{st.get('real_time_factor') or 0:.1f}",
            f"**Sim time** {st.get('sim_time_s') or 0:.1f} / {_g(duration)} s",
            f"**Friction** μ = {_g(friction)} · **target** {_g(target)}°",
        ]
        w = st.get("weights")
        if w:
            lines.append(
                f"**Weights** w1 {_fmt_weight(w['w1'])} · w2 {_fmt_weight(w['w2'])} · "
                f"w3 {_fmt_weight(w['w3'])}"
            )
        f = st.get("features")
        if f:
            lines.append(f"**s1** {f['s1_deg']:+.1f}° · **s3** {f['s3']:.2f} · **s4** {f['s4']:.2f}")
        if st.get("failure"):
            lines.append(f"**Failure:** {st['failure']}")
        if st.get("error"):
            lines.append(f"**Error:** {st['error']}")
        return "  \n".join(lines)

    def _links_markdown(self, run_id: str | None) -> str:
        if not run_id or not self.links_base:
            return ""
        base = f"{self.links_base}/api/runs/{run_id}"
        names = ("metrics.csv", "events.jsonl", "config.json", "summary.json", "bundle.zip")
        return "**Logs** " + " · ".join(f"[{n}]({base}/{n})" for n in names)

    def curves(self, history: DownsampledHistory, motoneurons: np.ndarray | None) -> None:
        cols = dict(zip(CURVE_COLUMNS, history.columns(), strict=True))
        t = cols["t_s"]
        # Weights in units of 1e-3: the axis can only show a few digits.
        self.weights_plot.data = (t, 1e3 * cols["w1"], 1e3 * cols["w2"], 1e3 * cols["w3"], cols["friction"])
        self.reward_plot.data = (t, cols["reward"], cols["td_error"])
        self.heading_plot.data = (t, _wrap_deg(cols["heading_deg"]), cols["target_deg"])
        self.features_plot.data = (t, cols["s3"], cols["s4"])
        if motoneurons is not None:
            x = np.arange(1, len(motoneurons) + 1, dtype=float)
            self.mn_plot.data = (x, motoneurons[:, 0].astype(float), motoneurons[:, 1].astype(float))

    def trail(self, trail: TrailBuffer) -> None:
        scene = self.server.scene
        for index in [i for i in self._trail_nodes if i < trail.first_chunk_index]:
            self._trail_nodes.pop(index).remove()
            self._trail_sent.pop(index, None)
        for index in range(trail.first_chunk_index, trail.last_chunk_index + 1):
            pts = trail.chunk(index)
            if len(pts) < 2 or self._trail_sent.get(index) == len(pts):
                continue  # nothing new: full chunks are sent once
            seg = np.empty((len(pts) - 1, 2, 3), dtype=np.float32)
            seg[:, 0, :2] = pts[:-1, :2]
            seg[:, 1, :2] = pts[1:, :2]
            seg[:, :, 2] = 0.002
            colors = np.repeat(friction_rgb(pts[1:, 2])[:, None, :], 2, axis=1)
            self._trail_nodes[index] = scene.add_line_segments(
                f"/trail/c{index}", points=seg, colors=colors, thickness=0.012
            )
            self._trail_sent[index] = len(pts)


def _wrap_deg(deg: np.ndarray) -> np.ndarray:
    """Angles in (-180, 180]."""
    return (np.asarray(deg) + 180.0) % 360.0 - 180.0
