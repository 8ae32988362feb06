"""Frames of a run (issue 34, item 3): the Gymnasium environment's ``render_mode="rgb_array"`` and
Gymnasium's RecordVideo on it. MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, so each
check runs in a Python of its own with ``MUJOCO_GL=egl`` (Mesa's EGL, which ``make test-slow``
installs)."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.slow  # a fresh interpreter, MuJoCo and an EGL context each: 3-6 s

pytest.importorskip("gymnasium")


def run_egl(code: str) -> dict:
    """Run ``code`` in a fresh Python with MUJOCO_GL=egl; it prints one JSON object last."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_render_gives_frames_of_the_moving_snake():
    out = run_egl(
        """
        import json
        import gymnasium as gym
        import numpy as np
        import snakecpg.learning.env  # registers snakecpg/CPGSnake-v0

        env = gym.make("snakecpg/CPGSnake-v0", render_mode="rgb_array", render_size=(320, 240))
        env.reset(seed=0)
        first = env.render()
        for _ in range(20):
            env.step(np.array([0.5, 0.5]))
        later = env.render()
        again = env.render()
        env.close()
        print(json.dumps({
            "shape": list(first.shape), "dtype": str(first.dtype), "fps": env.metadata["render_fps"],
            "changed": float(np.abs(later.astype(int) - first).mean()), "spread": float(first.std()),
            "same": bool((later == again).all()),
        }))
        """
    )
    assert out["shape"] == [240, 320, 3] and out["dtype"] == "uint8" and out["fps"] == 10
    assert out["spread"] > 5.0  # not a blank frame: the snake stands out from the floor
    assert out["changed"] > 0.1  # 2 s of crawling (about 2.5 m) moves the body in the frame
    assert out["same"]  # the same state renders the same frame


def test_record_video_writes_an_episode_of_the_expected_frames(tmp_path):
    out = run_egl(
        f"""
        import json
        from pathlib import Path
        import gymnasium as gym
        import imageio.v3 as iio
        import numpy as np
        import snakecpg.learning.env
        from gymnasium.wrappers import RecordVideo

        env = gym.make("snakecpg/CPGSnake-v0", render_mode="rgb_array", config={{"duration_s": 2.0}})
        env = RecordVideo(env, video_folder="{tmp_path}", episode_trigger=lambda e: True,
                          disable_logger=True)
        env.reset(seed=0)
        steps, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.array([0.55, 0.45]))
            steps += 1
            done = terminated or truncated
        env.close()
        (video,) = Path("{tmp_path}").glob("*.mp4")
        frames = iio.imread(video)
        print(json.dumps({{"steps": steps, "frames": int(frames.shape[0]), "size": list(frames.shape[1:])}}))
        """
    )
    # The reset's frame and one per step (20 control intervals of 0.1 s), 640 x 480.
    assert out["steps"] == 20 and out["frames"] == 21 and out["size"] == [480, 640, 3]


def test_without_a_render_mode_render_is_none_and_a_bad_mode_or_size_is_refused(monkeypatch):
    from snakecpg.learning.env import CPGSnakeEnv
    from snakecpg.sim.render import RenderError

    env = CPGSnakeEnv(config={"duration_s": 1.0})
    env.reset(seed=0)
    assert env.render() is None
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        CPGSnakeEnv(render_mode="film")
    # "human" is a window: without a display, a clear error that names the alternatives.
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RenderError, match="needs a display.*rgb_array.*LiveView"):
        CPGSnakeEnv(render_mode="human")
    with pytest.raises(RenderError, match="width: an integer from 16 to 1920"):
        CPGSnakeEnv(render_mode="rgb_array", render_size=(4000, 480))
