"""``snakecpg film RUN_DIR``: a run, or a stretch of it, as an mp4.

Each frame is the snake at the frame's sim time, from the run's pose log (a record every control
step, 0.1 s) **interpolated** linearly between the two records around it (every coordinate of the
logged configuration is continuous: :meth:`snakecpg.learning.record.pose_log.PoseLog.interpolated`),
rendered by MuJoCo's offscreen renderer (:class:`snakecpg.sim.render.FrameRenderer`, the camera
following the body's centroid) with the floor's patches on the ground (tinted by friction, as on the
dashboard) and an overlay of the sim time, the friction under the head, w1, w2, w3 and the reward
(metrics.csv's row at or before the frame's time). Interpolating rather than re-simulating keeps a
film of a 3000 s run's last minute from costing its first 2940 s; a frame between two records is a
blend of poses the snake had, not a simulated state.

Rendering needs an OpenGL context made before mujoco is imported: :func:`main` (``python -m
snakecpg.learning.studies.film``) is what ``snakecpg film`` runs in a Python of its own with
``MUJOCO_GL=egl`` unless set otherwise. Frames are encoded with imageio-ffmpeg's ffmpeg (H.264,
yuv420p, so width and height must be even; x264's "veryfast" preset, crf 20). Cost: 60 s of a run
at 30 fps, 640 x 480, 1801 frames in 87 s on this project's idle 2-core machine, 48 ms a frame
(docs/performance.md#films).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

FILM_FILE = "film.mp4"
"""A run's film, in its folder (``snakecpg film`` writes it there unless ``--out`` says)."""
MAX_SECONDS = 3600.0
"""The longest stretch one film may show (sim s)."""
MAX_FPS = 60


FLAGS = {"start_s": "--from", "end_s": "--to", "fps": "--fps", "size": "--size", "ghost": "--ghost"}
"""The flag of each :func:`film` parameter a :class:`FilmError` can be about."""


class FilmError(ValueError):
    """A film that cannot be made: a stretch outside the run, a bad size or rate (or no pose log:
    :class:`NoPoseLog`). ``fields``: the :func:`film` parameters it is about; ``detail``: what is
    wrong; ``where``: the run folder it is about, if any. The message is ``"--flag[/--flag]: [where:]
    detail"``, as the command line says it."""

    def __init__(self, detail: str, fields: tuple[str, ...] = (), where: str = "") -> None:
        self.detail = detail
        self.fields = fields
        flags = "/".join(FLAGS[f] for f in fields)
        super().__init__(": ".join(part for part in (flags, where, detail) if part))


class NoPoseLog(FilmError):
    """The run folder (``where``; the ghost's if ``fields`` is ("ghost",)) has no pose log, or no
    record in it yet."""


def check_film(width_px: int, height_px: int, fps: float) -> None:
    """Raise :class:`FilmError` unless the size is within the renderer's range and even, and the rate
    in (0, MAX_FPS]."""
    from snakecpg.sim.render import RenderError, check_size

    try:
        check_size(width_px, height_px)
    except RenderError as exc:
        raise FilmError(str(exc), ("size",)) from None
    if width_px % 2 or height_px % 2:
        raise FilmError(f"width and height must be even (H.264), got {width_px}x{height_px}", ("size",))
    if not (isinstance(fps, int | float) and math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise FilmError(f"a number in (0, {MAX_FPS}], got {fps!r}", ("fps",))


class FilmScene:
    """The frames of one run (and its ghost): :meth:`frame` renders the run at a sim time, as a
    film shows it (pose, patches, ghost, overlay), before encoding."""

    def __init__(
        self, run_dir: str | Path, size: tuple[int, int] = (640, 480), ghost: str | Path | None = None
    ):
        import mujoco

        from snakecpg.learning.config.records import from_record
        from snakecpg.learning.record.files import read_config, read_events, read_metrics
        from snakecpg.learning.run.floor import floor_history
        from snakecpg.sim.model import build_mjcf
        from snakecpg.sim.render import FrameRenderer

        self.run_dir = Path(run_dir)
        self.log, self.first_s, self.last_s = _pose_log(self.run_dir)
        cfg = from_record(read_config(self.run_dir)["config"])
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(cfg.system.model, cfg.system.motor))
        self.data = mujoco.MjData(self.model)
        self._links = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"link_{i}")
            for i in range(cfg.system.model.n_links)
        ]
        self.metrics = read_metrics(self.run_dir)
        self.history = floor_history(cfg.floor_patches, read_events(self.run_dir))
        self.ghost = None
        if ghost is not None:
            ghost_log, first, last = _pose_log(Path(ghost), ("ghost",))
            ghost_cfg = from_record(read_config(ghost)["config"])
            model = mujoco.MjModel.from_xml_string(build_mjcf(ghost_cfg.system.model, ghost_cfg.system.motor))
            self.ghost = (model, mujoco.MjData(model), ghost_log, first, last)
        self.renderer = FrameRenderer(self.model, *size)

    def frame(self, t_s: float) -> np.ndarray:
        """The film's frame at sim time ``t_s``: (height, width, 3) uint8."""
        import mujoco
        from PIL import Image, ImageDraw

        from snakecpg.learning.run.floor import floor_at

        self.data.qpos[:] = self.log.interpolated(t_s)[1]
        mujoco.mj_kinematics(self.model, self.data)
        centroid = self.data.geom_xpos[self._links, :2].mean(axis=0)
        ghosts = []
        if self.ghost is not None and self.ghost[3] - 1e-9 <= t_s <= self.ghost[4] + 1e-9:
            model, data, log, _, _ = self.ghost
            data.qpos[:] = log.interpolated(t_s)[1]
            mujoco.mj_kinematics(model, data)
            ghosts.append((model, data))
        rgb = self.renderer.frame(self.data, centroid, _patch_geoms(floor_at(self.history, t_s)), ghosts)
        image = Image.fromarray(rgb)
        _overlay(ImageDraw.Draw(image), self.metrics, t_s)
        return np.asarray(image, dtype=np.uint8)

    def close(self) -> None:
        self.renderer.close()


def _pose_log(run_dir: Path, fields: tuple[str, ...] = ()) -> tuple[Any, float, float]:
    """The run's pose log and its first and last times; :class:`NoPoseLog` without one (``fields``:
    ("ghost",) for the ghost's folder)."""
    from snakecpg.learning.record.pose_log import PoseLog

    if not PoseLog.exists(run_dir):
        detail = "no pose log (pose.bin): not a run folder, or its run had pose_log off"
        raise NoPoseLog(detail, fields, str(run_dir))
    log = PoseLog(run_dir)
    times = log.times()
    if len(times) == 0:
        raise NoPoseLog("the pose log has no records yet", fields, str(run_dir))
    return log, float(times[0]), float(times[-1])


def film(
    run_dir: str | Path,
    out: str | Path | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    progress: bool = True,
    ghost: str | Path | None = None,
    on_frame: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Render the run in ``run_dir`` from ``start_s`` to ``end_s`` (sim s; default its whole pose
    log) at ``fps`` frames per sim second and ``size`` (width, height) px into ``out`` (default the
    run folder's film.mp4), with the run in ``ghost`` (another run folder, if given) drawn translucent
    on the same time axis where its pose log covers the frame's time; ``on_frame(done, total)`` is
    called after each frame. Returns the film's path, frames, size, stretch and wall time."""
    import time

    import imageio_ffmpeg
    from tqdm import tqdm

    run_dir = Path(run_dir)
    width, height = size
    start, end, n_frames = film_plan(run_dir, start_s, end_s, fps, size)
    scene = FilmScene(run_dir, size, ghost)
    out_path = Path(out) if out is not None else run_dir / FILM_FILE
    writer = imageio_ffmpeg.write_frames(
        str(out_path), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
        macro_block_size=1, ffmpeg_log_level="error", output_params=["-crf", "20", "-preset", "veryfast"],
    )  # fmt: skip
    writer.send(None)
    began = time.perf_counter()
    try:
        for k in tqdm(range(n_frames), desc="film", unit="frame", disable=not progress, file=sys.stderr):
            writer.send(scene.frame(min(start + k / fps, end)).tobytes())
            if on_frame is not None:
                on_frame(k + 1, n_frames)
    finally:
        writer.close()
        scene.close()
    return {
        "path": str(out_path),
        "frames": n_frames,
        "size": [width, height],
        "fps": fps,
        "from_s": start,
        "to_s": end,
        "wall_s": time.perf_counter() - began,
    }


def film_plan(
    run_dir: str | Path,
    start_s: float | None,
    end_s: float | None,
    fps: float,
    size: tuple[int, int],
    max_frames: int | None = None,
) -> tuple[float, float, int]:
    """The stretch a film of ``run_dir`` shows, ``(from_s, to_s, frames)``: ``start_s`` and
    ``end_s`` (sim s; None: the pose log's first and last record) checked to lie inside the pose log
    in order, at most MAX_SECONDS apart, and the size and rate checked (:func:`check_film`), and the
    frames at most ``max_frames`` if given; :class:`FilmError` naming the flag otherwise."""
    width, height = size
    check_film(width, height, fps)
    _, first, last = _pose_log(Path(run_dir))
    start = first if start_s is None else float(start_s)
    end = last if end_s is None else float(end_s)
    if not (math.isfinite(start) and math.isfinite(end) and first - 1e-9 <= start < end <= last + 1e-9):
        raise FilmError(
            f"a stretch inside the run's pose log, {first:g} to {last:g} s, with from < to; "
            f"got {start:g} to {end:g}",
            ("start_s", "end_s"),
        )
    if end - start > MAX_SECONDS:
        raise FilmError(f"at most {MAX_SECONDS:g} s in one film, got {end - start:g}", ("start_s", "end_s"))
    n_frames = int(math.floor((end - start) * fps + 1e-9)) + 1
    if max_frames is not None and n_frames > max_frames:
        raise FilmError(
            f"at most {max_frames} frames in one film, got {n_frames} ({end - start:g} s at {fps:g} fps)",
            ("start_s", "end_s", "fps"),
        )
    return start, end, n_frames


def _patch_geoms(patches: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Thin translucent slabs on the floor, one per patch, in its friction's colour (the dashboard's)."""
    from snakecpg.sim.render import friction_rgb

    out = []
    for p in patches:
        rgba = (*(friction_rgb(p["friction"])[0] / 255.0), 0.8)
        if p["shape"] == "disc":
            out.append(
                {
                    "type": "cylinder",
                    "size": (p["radius_m"], 0.003),
                    "pos": (p["x_m"], p["y_m"]),
                    "rgba": rgba,
                }
            )
        else:
            out.append(
                {
                    "type": "box",
                    "size": (p["size_x_m"] / 2, p["size_y_m"] / 2, 0.003),
                    "pos": (p["x_m"], p["y_m"]),
                    "angle_deg": p["angle_deg"],
                    "rgba": rgba,
                }
            )
    return out


def _overlay(draw: Any, metrics: dict[str, np.ndarray], t_s: float) -> None:
    """Sim time, friction, w1, w2, w3 and the reward of metrics.csv's row at or before ``t_s``."""
    ts = metrics["t_s"]
    i = max(0, int(np.searchsorted(ts, t_s + 1e-9)) - 1) if len(ts) else None
    lines = [f"t = {t_s:7.1f} s"]
    if i is not None:
        row = {name: float(values[i]) for name, values in metrics.items()}
        lines += [
            f"floor friction {row['friction']:g}",
            f"w1 {row['w1']:+.4f}  w2 {row['w2']:+.4f}  w3 {row['w3']:+.3f}",
            f"reward {row['reward']:+.3f}",
        ]
    text = "\n".join(lines)
    box = draw.multiline_textbbox((8, 6), text)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255))
    draw.multiline_text((8, 6), text, fill=(20, 20, 20))


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"WIDTHxHEIGHT, e.g. 640x480, not {text!r}") from None
    return w, h


def make_parser() -> argparse.ArgumentParser:
    """The flags of ``snakecpg film`` (the command line parses them too, for its --help)."""
    p = argparse.ArgumentParser(prog="snakecpg film", description="a run, or a stretch of it, as an mp4")
    add_film_arguments(p)
    return p


def film_argv(args: argparse.Namespace) -> list[str]:
    """The command line that parses back to ``args``' film options (what ``snakecpg film`` hands
    :func:`main` in a Python of its own), read off :func:`make_parser`'s own arguments."""
    argv: list[str] = []
    for action in make_parser()._actions:
        value = getattr(args, action.dest, None)
        if not action.option_strings:
            argv.append(str(value))  # the run folder
        elif isinstance(action, argparse._StoreTrueAction):
            argv += [action.option_strings[0]] if value else []
        elif value is not None and action.dest != "help":
            if isinstance(value, tuple):  # --size
                value = "x".join(str(v) for v in value)
            argv += [action.option_strings[0], repr(value) if isinstance(value, float) else str(value)]
    return argv


def film_process(argv: list[str]) -> tuple[list[str], dict[str, str]]:
    """The command and environment that run :func:`main` with ``argv`` in a Python of its own:
    MuJoCo reads MUJOCO_GL once, when first imported, so it is set there (EGL unless set already)."""
    import os

    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL") or "egl"}
    return [sys.executable, "-m", "snakecpg.learning.studies.film", *argv], env


def add_film_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="the run folder (with its pose log)")
    p.add_argument(
        "--from", dest="start_s", type=float, default=None, help="start (sim s; default the log's first)"
    )
    p.add_argument("--to", dest="end_s", type=float, default=None, help="end (sim s; default the log's last)")
    p.add_argument("--fps", type=float, default=30.0, help=f"frames per sim second (at most {MAX_FPS})")
    p.add_argument(
        "--size", type=_size, default=(640, 480), metavar="WxH", help="frame size, even, at most 1920x1080"
    )
    p.add_argument("--out", default=None, help=f"the mp4 (default RUN_DIR/{FILM_FILE})")
    p.add_argument(
        "--ghost", default=None, metavar="RUN_DIR", help="another run drawn translucent on the same time axis"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--progress-json",
        action="store_true",
        help='for a program that watches: {"frames_done": K, "frames": N} lines on stdout, twice a second',
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")


def _progress_lines(period_s: float = 0.5) -> Callable[[int, int], None]:
    """An ``on_frame`` that prints ``{"frames_done": K, "frames": N}`` lines, one each ``period_s``
    and one for the last frame."""
    import time

    last = [-1e9]

    def on_frame(done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - last[0] >= period_s:
            last[0] = now
            print(json.dumps({"frames_done": done, "frames": total}), flush=True)

    return on_frame


def main(argv: list[str] | None = None) -> int:
    """Make the film (run in a Python whose MUJOCO_GL is set before mujoco is imported)."""
    args = make_parser().parse_args(argv)
    try:
        result = film(
            args.run_dir, args.out, args.start_s, args.end_s, args.fps, args.size, not args.quiet, args.ghost,
            _progress_lines() if args.progress_json else None,
        )  # fmt: skip
    except (FilmError, OSError) as exc:
        print(f"snakecpg film: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{result['path']}: {result['frames']} frames, {result['size'][0]}x{result['size'][1]}, "
            f"{result['from_s']:g}-{result['to_s']:g} s at {result['fps']:g} fps, {result['wall_s']:.1f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
