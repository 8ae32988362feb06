"""What a film costs the run beside it: ``python -m snakecpg.server.tools.bench --film``
(:func:`run_film_bench`).

``snakecpg serve`` trains at max speed (the page's fastest); a finished run in the same runs folder
(trained first, headless) is filmed through the API (``POST /api/runs/{id}/film``, 60 s at 30 fps,
640 x 480 by default) while the live run's real-time factor is measured; the same window with no film
comes before and after, and the ratio is the film's cost. The film job's own wall time and frames
come with it. Numbers depend on the machine and what else it runs: compare ratios from one run.
"""

from __future__ import annotations

import signal
import tempfile
import time
from pathlib import Path
from typing import Any

from snakecpg.server.tools.served import get_json, post, served_rtf, start_server, stop_server, wait_status


def _finished_run(runs_dir: Path, duration_s: float) -> str:
    """Train a run headless into ``runs_dir``; its id."""
    from snakecpg.learning.config.run import RunConfig
    from snakecpg.learning.config.validate import from_dict
    from snakecpg.learning.run.trainer import train

    cfg = from_dict(RunConfig, {"duration_s": duration_s, "seed": 0})
    trainer, _ = train(cfg, runs_dir=runs_dir, plots=False)
    return trainer.plant.run_id


def run_film_bench(
    film_s: float = 60.0, fps: float = 30.0, size: tuple[int, int] = (640, 480), window_s: float = 20.0
) -> dict[str, Any]:
    """The live run's real-time factor alone, while a film of ``film_s`` sim s renders, and alone
    again; their ratio; the film job's figures."""
    with tempfile.TemporaryDirectory() as tmp:
        runs_dir = Path(tmp)
        filmed = _finished_run(runs_dir, film_s + 1.0)
        proc, base = start_server(runs_dir, "--duration-s", "100000", capture=False)  # never ends meanwhile
        try:
            wait_status(base, lambda st: st["state"] == "running")
            post(base, "/api/speed", {"factor": "max"})
            time.sleep(2.0)
            before = served_rtf(base, window_s)
            body = {"from_s": 0.5, "to_s": 0.5 + film_s, "fps": fps, "width": size[0], "height": size[1]}
            job = post(base, f"/api/runs/{filmed}/film", body)
            time.sleep(3.0)  # the film's Python starts (imports, EGL context)
            during = served_rtf(base, window_s)
            while job["state"] == "rendering":
                time.sleep(1.0)
                job = get_json(base, f"/api/runs/{filmed}/film")
            after = served_rtf(base, window_s)
        finally:
            stop_server(proc, signal.SIGINT)
    alone = (before + after) / 2
    return {
        "rtf_alone_before": before,
        "rtf_with_film": during,
        "rtf_alone_after": after,
        "ratio_with_film_to_alone": during / alone,
        "film_state": job["state"],
        "film_frames": job["frames"],
        "film_wall_s": job["wall_s"],
        "film_ms_per_frame": 1000 * job["wall_s"] / job["frames"],
        "film": {"sim_s": film_s, "fps": fps, "size": list(size)},
        "window_s": window_s,
    }
