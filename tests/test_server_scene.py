"""The viser dashboard on a real viser server (port 0), fed by a real Trainer, without a browser."""

from concurrent.futures import Future
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from learning.config import ExperimentConfig
from learning.experiment import Trainer
from server.commands import NewRun, SetFriction
from server.history import DownsampledHistory, TrailBuffer
from server.scene import ViserDashboard
from server.worker import CURVE_COLUMNS, Frame, link_centres


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def recording_submit():
    sent = []

    def submit(command):
        sent.append(command)
        f = Future()
        f.set_result({})
        return f

    return sent, submit


def test_port_zero_is_ephemeral_and_loopback(server):
    assert server.get_port() > 0


def test_publishing_real_poses_curves_and_trail(server):
    cfg = ExperimentConfig()
    sent, submit = recording_submit()
    dash = ViserDashboard(server, submit, lambda o: cfg, cfg, links_base="http://127.0.0.1:8000")
    trainer = Trainer(cfg, runs_dir=None, plots=False)
    history = DownsampledHistory(len(CURVE_COLUMNS))
    trail = TrailBuffer(spacing_m=0.01)
    for _ in range(20):
        rec = trainer.step()
        history.append(
            (rec.t_s, *rec.weights, rec.friction, rec.reward, rec.td_error, rec.value, 0, 0, 0, 1, 2)
        )
        trail.append(rec.head_xy[0], rec.head_xy[1], rec.friction)
    pos, wxyz = trainer.system.body_poses()
    centroid = link_centres(pos[:10], wxyz, cfg.system.model).mean(axis=0)
    np.testing.assert_allclose(centroid, trainer.system.link_positions().mean(axis=0), atol=1e-9)
    frame = Frame("r", trainer.sim_time_s, pos, wxyz, trainer.system.motoneurons(), tuple(centroid), 0.0, 1.0)
    dash.run_started({"run_id": "r", "state": "running"})
    dash.frame(frame)
    dash.frame(frame)  # every other frame also moves the MN bars
    root = np.asarray(dash.snake_root.position)
    np.testing.assert_allclose(root[:2], centroid, atol=1e-6)
    np.testing.assert_allclose(dash.links.batched_positions + root, pos[:10], atol=1e-6)
    np.testing.assert_allclose(dash.wheels.batched_wxyzs, wxyz[10:], atol=1e-6)
    assert dash.bars.batched_positions.shape == (200, 3)
    assert np.all(dash.bars.batched_scales[:, 2] > 0)
    np.testing.assert_allclose(dash.target.position[:2], centroid, atol=1e-6)
    # The grid moves with the snake in whole 1 m sections.
    assert tuple(dash.grid.position[:2]) == (round(centroid[0]), round(centroid[1]))

    dash.curves(history, trainer.system.motoneurons())
    t, w1 = dash.weights_plot.data[0], dash.weights_plot.data[1]
    assert len(t) == 20 and t[-1] == pytest.approx(2.0) and len(w1) == 20
    assert len(dash.mn_plot.data[1]) == 100
    dash.trail(trail)
    assert dash._trail_nodes and all(n.points.shape[1:] == (2, 3) for n in dash._trail_nodes.values())

    status = {
        "run_id": "r-1",
        "state": "running",
        "seed": 0,
        "speed": "x1",
        "real_time_factor": 1.0,
        "sim_time_s": 2.0,
        "duration_s": 3000.0,
        "friction": 0.1,
        "target_heading_deg": 0.0,
        "weights": {"w1": 0.0, "w2": 0.0, "w3": 0.0},
        "features": {"s1_deg": 1.0, "s2_rad": 0.0, "s3": 1.0, "s4": 2.0},
        "failure": None,
        "error": None,
    }
    dash.status(status)
    assert "r-1" in dash.status_md.content and "RUNNING" in dash.status_md.content
    assert "http://127.0.0.1:8000/api/runs/r-1/metrics.csv" in dash.links_md.content
    assert dash.friction_in.value == 0.1  # the control shows the live friction
    assert sent == []  # showing a value sends no command
    dash.status({**status, "failure": "non-finite state", "state": "failed"})
    assert "non-finite state" in dash.status_md.content


def test_gui_callbacks_only_queue_validated_commands(server):
    cfg = ExperimentConfig()
    sent, submit = recording_submit()
    dash = ViserDashboard(server, submit, lambda o: cfg, cfg)
    event = SimpleNamespace(client=None)
    dash._friction(event, 0.1)
    dash._friction(event, float("nan"))
    dash._friction(event, 0.0)
    dash._friction(event, 11.0)
    assert len(sent) == 1 and isinstance(sent[0], SetFriction)
    assert sent[0].value == 0.1 and sent[0].source == "viser"
    dash._send(event, NewRun(cfg))
    assert isinstance(sent[1], NewRun)


def test_read_only_mode_has_no_controls(server):
    cfg = ExperimentConfig()
    dash = ViserDashboard(server, recording_submit()[1], lambda o: cfg, cfg, read_only=True)
    assert not hasattr(dash, "friction_in")
    dash.status({"run_id": None, "state": "idle", "friction": 1.0})  # no control to update
    assert "No run" in dash.status_md.content
