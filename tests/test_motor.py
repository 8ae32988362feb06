"""The faithful plant's parts: DC gear motors with a torque-speed line and a lag, wheels with rolling
resistance, the two plants as presets (sim/motor.py, sim/model.py, learning/config/presets.py).

Real MuJoCo throughout; each check is short (a few simulated seconds)."""

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from snakecpg.learning.config.presets import PLANTS, plant_of, with_plant
from snakecpg.learning.config.records import from_record, identity_dict
from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.config.validate import to_dict
from snakecpg.learning.experiments.catalog import find_experiment
from snakecpg.learning.run.trainer import Trainer
from snakecpg.server.live.history import DownsampledHistory
from snakecpg.server.live.status import CURVE_COLUMNS, curves_of
from snakecpg.sim.coupled import CoupledConfig, CoupledSystem
from snakecpg.sim.model import SnakeModelConfig
from snakecpg.sim.motor import XL430_NO_LOAD_SPEED_RAD_S, XL430_STALL_TORQUE_NM, MotorConfig

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
DC = MotorConfig(kind="dc")


def crawl(cfg: CoupledConfig, friction: float = 1.0, seconds: float = 6.0, drive: float = 0.5):
    """Advance a fresh system at ``friction``; return it and its interval results after 2 s."""
    system = CoupledSystem(cfg)
    system.set_friction(friction)
    results = [system.advance(drive, drive) for _ in range(int(round(seconds / cfg.control_interval_s)))]
    return system, results[int(round(2.0 / cfg.control_interval_s)) :]


def test_the_default_plant_is_the_ideal_one_with_no_limits_and_the_faithful_ones_has_them():
    m = CoupledSystem(with_plant(RunConfig(), "faithful").system).model
    assert (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE).all() and m.actuator_ctrllimited.all()
    assert (m.dof_frictionloss > 0).sum() == 20  # the wheels' hinges
    assert plant_of(RunConfig()) == "ideal"
    m = CoupledSystem(CoupledConfig()).model
    assert (m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE).all()
    assert (m.actuator_dyntype == mujoco.mjtDyn.mjDYN_NONE).all()
    assert not m.actuator_ctrllimited.any()
    assert (m.dof_frictionloss == 0).all()


def test_a_dc_motor_gives_the_joint_what_the_kernel_says_it_delivers():
    """The MJCF's gain and bias and the joint's damping add up to the torque the compiled step
    reports (stall (v - w / w_0) about +z): MuJoCo's actuator force plus its damper force at the
    step's start equal -delivered."""
    system, _ = crawl(CoupledConfig(motor=DC), seconds=1.0)
    d = system.data
    applied = d.actuator_force + d.qfrc_damper[system.joint_dadr]
    np.testing.assert_allclose(applied, -system.delivered, atol=1e-9)


def test_an_unsaturated_dc_motor_delivers_eq_1s_whole_torque():
    """Below its torque-speed line the motor delivers eq. (1)'s torque with its damping term: the
    crawl is the ideal plant's up to the integrator's handling of the damping (a few per cent)."""
    _, ideal = crawl(CoupledConfig())
    system, dc = crawl(CoupledConfig(motor=DC))
    assert max(r.motor_saturated for r in dc) == 0.0  # the XL430 at 11.1 V never binds in this gait
    v_ideal = np.mean([r.head_velocity_along_mps for r in ideal])
    v_dc = np.mean([r.head_velocity_along_mps for r in dc])
    assert v_dc == pytest.approx(v_ideal, rel=0.05)
    t_ideal = np.mean([r.torque_sq_sum for r in ideal])
    t_dc = np.mean([r.torque_sq_sum for r in dc])
    assert t_dc == pytest.approx(t_ideal, rel=0.1)


def test_a_weak_motor_binds_and_delivers_less():
    weak = MotorConfig(kind="dc", stall_torque_nm=0.2, no_load_speed_rad_s=3.0)
    _, ideal = crawl(CoupledConfig())
    system, dc = crawl(CoupledConfig(motor=weak))
    saturated = np.mean([r.motor_saturated for r in dc])
    assert saturated > 0.3
    assert np.mean([r.torque_sq_sum for r in dc]) < 0.5 * np.mean([r.torque_sq_sum for r in ideal])
    # Step by step, what it delivers lies within its line at the speed the step began with.
    one_step = CoupledConfig(motor=weak, control_interval_s=SnakeModelConfig().timestep_s)
    system = CoupledSystem(one_step)
    on_the_line = 0
    for _ in range(500):
        speed = -system.data.qvel[system.joint_dadr]
        system.advance(0.5, 0.5)
        low, high = weak.torque_range(speed)
        assert (system.delivered <= high + 1e-9).all() and (system.delivered >= low - 1e-9).all()
        on_the_line += int(np.isclose(system.delivered, high).sum() + np.isclose(system.delivered, low).sum())
    assert on_the_line > 0


def test_the_lag_filters_the_voltage_command():
    lagged = MotorConfig(kind="dc", lag_s=0.05)
    system, _ = crawl(CoupledConfig(motor=lagged), seconds=1.0)
    assert system.model.na == system.n_joints
    assert (system.model.actuator_dyntype == mujoco.mjtDyn.mjDYN_FILTEREXACT).all()
    act, ctrl = system.data.act, system.data.ctrl
    assert np.all(np.abs(act) <= 1.0) and not np.allclose(act, ctrl, atol=1e-3)


def test_the_torque_range_is_the_motors_line():
    low, high = DC.torque_range(np.array([0.0, XL430_NO_LOAD_SPEED_RAD_S, -XL430_NO_LOAD_SPEED_RAD_S]))
    np.testing.assert_allclose(high, [XL430_STALL_TORQUE_NM, 0.0, 2 * XL430_STALL_TORQUE_NM])
    np.testing.assert_allclose(low, [-XL430_STALL_TORQUE_NM, -2 * XL430_STALL_TORQUE_NM, 0.0])
    assert MotorConfig(kind="ideal").torque_range(np.zeros(2))[1].tolist() == [math.inf, math.inf]


def test_rolling_resistance_is_a_dry_friction_on_each_wheel_and_slows_the_crawl():
    lossy = SnakeModelConfig(wheel_rolling_resistance=0.05)
    system, rolled = crawl(CoupledConfig(model=lossy))
    wheel_dofs = [
        system.model.jnt_dofadr[
            mujoco.mj_name2id(system.model, mujoco.mjtObj.mjOBJ_JOINT, f"wheel_{i}_{side}")
        ]
        for i in range(lossy.n_links)
        for side in ("left", "right")
    ]
    load = (lossy.link_mass_kg + 2 * lossy.wheel_mass_kg) * 9.81 / 2
    np.testing.assert_allclose(system.model.dof_frictionloss[wheel_dofs], 0.05 * load * lossy.wheel_radius_m)
    assert system.model.dof_frictionloss.sum() == pytest.approx(20 * 0.05 * load * lossy.wheel_radius_m)
    _, free = crawl(CoupledConfig(model=SnakeModelConfig(wheel_rolling_resistance=0.0)))
    assert np.mean([r.head_velocity_along_mps for r in rolled]) < 0.9 * np.mean(
        [r.head_velocity_along_mps for r in free]
    )


def test_the_presets_are_the_config_files():
    for name in PLANTS:
        doc = tomllib.loads((CONFIGS / f"{name}-plant.toml").read_text())
        assert doc == PLANTS[name]
        assert plant_of(with_plant(RunConfig(), name)) == name
    faithful = with_plant(RunConfig(), "faithful")
    assert faithful.system.motor.kind == "dc" and faithful.system.model.wheel_rolling_resistance > 0
    assert plant_of(replace(faithful, learner=replace(faithful.learner, drive_max=0.8))) is None


def test_an_ideal_plant_keeps_the_digests_and_old_records_replay_ideal():
    """Experiment digests leave the new fields out at their inert values (so old experiment folders
    stay the same experiment), and a config.json from before the fields existed is the ideal plant."""
    doc = identity_dict(with_plant(RunConfig(), "ideal"))
    assert "motor" not in doc["system"] and "wheel_rolling_resistance" not in doc["system"]["model"]
    faithful = identity_dict(with_plant(RunConfig(), "faithful"))
    assert faithful["system"]["motor"]["kind"] == "dc"
    assert faithful["system"]["model"]["wheel_rolling_resistance"] == 0.01
    old = to_dict(RunConfig())
    del old["system"]["motor"], old["system"]["model"]["wheel_rolling_resistance"]
    cfg = from_record(old)
    assert cfg.system.motor.kind == "ideal" and cfg.system.model.wheel_rolling_resistance == 0.0


def test_the_page_gets_each_joints_torque_and_its_limits(tmp_path):
    for plant, limited in (("ideal", False), ("faithful", True)):
        cfg = replace(with_plant(RunConfig(), plant), duration_s=5.0, pose_log=False)
        trainer = Trainer(cfg, runs_dir=str(tmp_path), plots=False)
        for _ in range(10):
            trainer.step()
        curves = curves_of(trainer, 10, DownsampledHistory(len(CURVE_COLUMNS)))
        trainer.close()
        assert len(curves.joint_torque_nm) == 9 and any(t != 0 for t in curves.joint_torque_nm)
        if limited:
            assert len(curves.torque_limit_high_nm) == len(curves.torque_limit_low_nm) == 9
            assert all(
                lo < t < hi
                for lo, t, hi in zip(
                    curves.torque_limit_low_nm,
                    curves.joint_torque_nm,
                    curves.torque_limit_high_nm,
                    strict=True,
                )
            )
        else:
            assert curves.torque_limit_high_nm == curves.torque_limit_low_nm == []


def test_the_faithful_paper_experiment_runs_the_faithful_plant():
    experiment = find_experiment("paper-faithful")
    configs = [experiment.config(run) for run in experiment.runs()]
    assert len(configs) == 10 and all(plant_of(cfg) == "faithful" for cfg in configs)
    assert configs[0].friction_schedule == ((0.0, 1.0), (1000.0, 0.1))
