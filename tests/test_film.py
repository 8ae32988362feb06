"""``snakecpg film`` (issue 34, item 1): a stretch of a run as an mp4, read back; and its clear
errors. Rendering runs in a Python of its own with MUJOCO_GL=egl (Mesa's EGL, which ``make
test-slow`` installs)."""

import imageio.v3 as iio
import numpy as np
import pytest

from snakecpg.learning.studies.film import FilmError, check_film

pytestmark = pytest.mark.slow  # a run, then a Python with MuJoCo and an EGL context: about 5 s


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 6 s run whose floor has a strip of ice from x = 2 m (the snake reaches it after about 1.5 s)."""
    from snakecpg.server.cli import main

    runs = tmp_path_factory.mktemp("film")
    code = main(
        ["train", "--duration", "6", "--seed", "0", "--floor-patches", "rect x=4 y=0 w=4 h=20 mu=0.05",
         "--runs-dir", str(runs), "--quiet", "--no-plots"]
    )  # fmt: skip
    assert code == 0
    (folder,) = runs.iterdir()
    return folder


def test_a_stretch_is_filmed_at_its_rate_and_size_with_the_overlay_and_the_patch(run_dir, snakecpg):
    out = run_dir / "stretch.mp4"
    done = snakecpg("film", run_dir, "--from", "1", "--to", "5", "--fps", "10", "--size", "320x240",
                    "--out", out, "--quiet")  # fmt: skip
    assert done.returncode == 0
    frames = iio.imread(out)
    assert frames.shape == (41, 240, 320, 3)  # 4 s at 10 frames per sim second, both ends included
    # The overlay: a white box at the top left holding dark text.
    corner = frames[0, 8:40, 8:80].reshape(-1, 3)
    assert (corner.min(axis=1) > 200).mean() > 0.5 and (corner.max(axis=1) < 100).any()
    # On the ice (orange, its friction's colour) late in the stretch, on the plain floor early on.
    orange = lambda f: ((f[..., 0] > 150) & (f[..., 2] < 80)).mean()  # noqa: E731
    assert orange(frames[-1]) > 0.3 > orange(frames[0])


def test_a_ghost_is_drawn_translucent_on_the_same_time_axis(run_dir, snakecpg, tmp_path):
    """The run as its own ghost: the ghost lies on the snake, pale blue and see-through, so every
    frame differs from the film without it, bluer where the snake is, and nowhere else."""
    plain, ghosted = tmp_path / "plain.mp4", tmp_path / "ghosted.mp4"
    common = ("--from", "1", "--to", "2", "--fps", "10", "--size", "320x240", "--quiet")
    assert snakecpg("film", run_dir, *common, "--out", plain).returncode == 0
    assert snakecpg("film", run_dir, *common, "--out", ghosted, "--ghost", run_dir).returncode == 0
    a, b = iio.imread(plain).astype(int), iio.imread(ghosted).astype(int)
    assert a.shape == b.shape == (11, 240, 320, 3)
    changed = np.abs(b - a).max(axis=-1) > 30  # pixels the ghost covers (beyond the codec's noise)
    assert all(frame.mean() > 0.002 for frame in changed)
    assert (b - a)[changed][:, 2].mean() > (b - a)[changed][:, 0].mean()  # bluer there
    assert changed.mean() < 0.2  # the snake's pixels, not the whole frame


def test_a_stretch_gives_the_same_frames_live_finished_and_replayed(run_dir, snakecpg, tmp_path):
    """The frames before encoding (FilmScene.frame) of one stretch, from the finished run, from the
    folder as it was while the run went (its logs cut at 4 s, as a live run's are), and from
    ``snakecpg replay``'s run: the same RGB, bit for bit."""
    import json
    import os
    import shutil
    import subprocess
    import sys

    from snakecpg.learning.record.pose_log import POSE_MAGIC, read_layout

    live = tmp_path / "live"
    shutil.copytree(run_dir, live)
    layout = read_layout(live / "pose.bin", POSE_MAGIC)
    raw = (live / "pose.bin").read_bytes()
    (live / "pose.bin").write_bytes(raw[: layout.header_bytes + 40 * layout.dtype.itemsize])  # to 4.0 s
    lines = (live / "metrics.csv").read_text().splitlines(keepends=True)
    (live / "metrics.csv").write_text("".join(lines[:41]))
    (live / "summary.json").unlink()
    assert snakecpg("replay", run_dir, "--runs-dir", tmp_path / "replays").returncode == 0
    (replayed,) = (tmp_path / "replays").iterdir()
    folders = {"finished": str(run_dir), "live": str(live), "replayed": str(replayed)}
    code = f"""
import json
from snakecpg.learning.studies.film import FilmScene
out = {{}}
for name, folder in {folders!r}.items():
    scene = FilmScene(folder, (160, 120))
    out[name] = [scene.frame(t).tobytes().hex() for t in (1.0, 1.55, 3.9)]
    scene.close()
print(json.dumps({{"same": out["finished"] == out["live"] == out["replayed"], "n": len(out["live"])}}))
"""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"same": True, "n": 3}


def film_main(*args) -> int:
    """``python -m snakecpg.learning.studies.film`` in this process: a bad stretch, size or rate is
    refused before anything renders."""
    from snakecpg.learning.studies.film import main

    try:
        return main([str(a) for a in args])
    except SystemExit as exc:  # argparse's refusal of a value it cannot parse
        return int(exc.code)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--ghost", "/nonexistent"], "--ghost: /nonexistent: no pose log"),
        (["--from", "2", "--to", "60"], "a stretch inside the run's pose log"),
        (["--from", "3", "--to", "2"], "with from < to"),
        (["--size", "4000x480"], "width: an integer from 16 to 1920"),
        (["--size", "321x240"], "must be even"),
        (["--size", "big"], "WIDTHxHEIGHT"),
        (["--fps", "0"], "--fps: a number in (0, 60]"),
    ],
)
def test_a_bad_stretch_size_or_rate_is_a_clear_error(run_dir, capsys, flags, message):
    assert film_main(run_dir, *flags, "--quiet") == 2
    assert message in capsys.readouterr().err


def test_a_folder_without_a_pose_log_is_a_clear_error(tmp_path, capsys):
    assert film_main(tmp_path, "--quiet") == 2
    assert "no pose log" in capsys.readouterr().err
    with pytest.raises(FilmError, match="even"):
        check_film(640, 479, 30)
