"""The CPG-coupled snake: it crawls, steers the documented way, and its physics behaves."""

import math

import mujoco
import numpy as np
import pytest

from snakecpg.learning.learner.features import body_heading
from snakecpg.sim.coupled import CoupledConfig, CoupledSystem
from snakecpg.sim.coupled_kernel import head_centre_velocity
from snakecpg.sim.model import SnakeModelConfig
from snakecpg.sim.motor import MotorConfig


def crawl(system: CoupledSystem, u_ln: float, u_rn: float, seconds: float):
    """Run with constant drives; return (headings rad, centroids (n, 2)) after each interval."""
    headings, centroids = [], []
    for _ in range(int(round(seconds / system.cfg.control_interval_s))):
        system.advance(u_ln, u_rn)
        links = system.link_positions()
        headings.append(body_heading(links))
        centroids.append(links.mean(axis=0))
    return np.unwrap(headings), np.array(centroids)


@pytest.fixture(scope="module")
def system():
    return CoupledSystem()


def test_model_has_the_paper_structure(system):
    m = system.model
    assert system.n_joints == 9 and m.nu == 9
    assert len(system.link_bodies) == 10 and len(system.wheel_bodies) == 20
    # Every wheel hinge is passive: the only actuators are the 9 yaw motors.
    assert set(m.actuator_trnid[:, 0]) == {
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"joint_{i}") for i in range(9)
    }


def test_reset_is_straight_at_rest_with_a_running_cpg(system):
    system.reset(heading_rad=0.3)
    assert np.allclose(system.joint_angles(), 0.0)
    assert np.allclose(system.data.qvel, 0.0)
    assert np.allclose(system.link_angles(), 0.3)
    mn = system.motoneurons()
    # Warmed up: the CPG is mid-rhythm, so some motoneurons are active, not all silent.
    assert mn.max() > 0.1


@pytest.mark.parametrize("mu, min_speed", [(1.0, 0.3), (0.1, 0.3)])
def test_symmetric_drive_crawls_forward(system, mu, min_speed):
    system.reset()
    system.set_friction(mu)
    headings, centroids = crawl(system, 0.5, 0.5, 20.0)
    speed = (centroids[-1, 0] - centroids[50, 0]) / 15.0
    # Measured 1.28 m/s at mu 1.0 and 0.68 m/s at mu 0.1 (docs/results.md); the bound leaves wide margin.
    assert speed > min_speed
    # Roughly straight: the body does not wander off by more than 20 deg.
    assert abs(headings[-1]) < math.radians(20)
    # Wheels on the floor: at many sampled instants most of the 20 wheel contacts (one per cambered
    # wheel) are present. They come and go together (docs/results.md, known limitations), and the
    # camber keeps each wheel's other end off the floor (no instant with more than 20).
    contacts = []
    for _ in range(100):
        system.advance(0.5, 0.5)
        contacts.append(system.data.ncon)
    assert np.mean(np.array(contacts) >= 10) > 0.3
    assert max(contacts) <= 20


@pytest.mark.parametrize("mu", [1.0, 0.1])
def test_more_left_drive_turns_left(system, mu):
    turns = {}
    for name, (u_l, u_r) in {"left": (0.6, 0.4), "right": (0.4, 0.6)}.items():
        system.reset()
        system.set_friction(mu)
        headings, _ = crawl(system, u_l, u_r, 20.0)
        turns[name] = headings[-1] - headings[50]  # over the last 15 s
    # Counter-clockwise (positive) for more left drive, clockwise for more right drive; measured
    # about +-21 deg/s at mu 1 and +-10 deg/s at mu 0.1, so 15 s give > 20 deg either way.
    assert turns["left"] > math.radians(20)
    assert turns["right"] < -math.radians(20)


def test_physics_does_not_depend_on_world_heading():
    """A rotated start gives the same motion, rotated (no axis-aligned friction artefact)."""
    results = []
    for heading_deg in (0.0, 45.0):
        s = CoupledSystem()
        s.reset(heading_rad=math.radians(heading_deg))
        headings, centroids = crawl(s, 0.6, 0.4, 10.0)
        rot = math.radians(-heading_deg)
        c, si = math.cos(rot), math.sin(rot)
        local = centroids @ np.array([[c, si], [-si, c]])
        results.append((headings[-1] - math.radians(heading_deg), local[-1]))
    (h0, p0), (h45, p45) = results
    assert abs(h0 - h45) < math.radians(1.0)
    assert np.linalg.norm(p0 - p45) < 0.02


def test_friction_change_takes_effect_at_next_step(system):
    system.reset()
    system.advance(0.5, 0.5)
    d = system.data

    def step_in_contact():
        # The wheels' contacts come and go together (docs/results.md, known limitations): step until present.
        for _ in range(100):
            mujoco.mj_step(system.model, d)
            if d.ncon > 0:
                return
        raise AssertionError("no wheel contact in 100 steps")

    system.set_friction(0.1)
    step_in_contact()
    assert np.allclose(d.contact.friction[: d.ncon, 0], 0.1)
    system.set_friction(1.0)
    step_in_contact()
    assert np.allclose(d.contact.friction[: d.ncon, 0], 1.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_friction_is_rejected(system, bad):
    with pytest.raises(ValueError):
        system.set_friction(bad)


@pytest.mark.slow  # 25 s at a 0.5 ms step, per wheel model: make test-slow
@pytest.mark.parametrize("wheels", ["cambered", "capsule"])
def test_timestep_matches_a_fine_reference(wheels):
    """The default 4 ms physics step (CPG at 2 ms) against a 0.5 ms reference (CPG at 0.5 ms), for
    each wheel model against a fine reference of itself.

    Measured (docs/results.md, 0.25 ms reference over 25 s): speed within 6 %, turn rate within 16 %
    at both frictions. Chaotic details differ, so the comparison is of rates over 20 s, not of end
    points.
    """

    def rates(timestep, substeps):
        model = SnakeModelConfig(timestep_s=timestep, wheel_model=wheels)
        s = CoupledSystem(CoupledConfig(model=model, cpg_substeps=substeps))
        headings, centroids = crawl(s, 0.6, 0.4, 25.0)
        path = np.linalg.norm(np.diff(centroids[50:], axis=0), axis=1).sum() / 20.0
        return path, (headings[-1] - headings[50]) / 20.0

    speed_ref, turn_ref = rates(0.0005, 1)
    speed, turn = rates(0.004, 2)
    assert speed == pytest.approx(speed_ref, rel=0.10)
    assert turn == pytest.approx(turn_ref, rel=0.25)


@pytest.mark.parametrize("native", [True, False], ids=["native-loop", "python-loop"])
@pytest.mark.parametrize(
    "bad_gain, motor", [(float("nan"), "dc"), (float("nan"), "ideal"), (1e6, "ideal"), (1e12, "ideal")]
)
def test_numerical_faults_are_detected_within_one_control_step(bad_gain, motor, native):
    """A NaN torque, a diverging state (MuJoCo would reset it) or an absurd torque (MuJoCo would
    zero it) all raise NumericalFault in the control step where they happen, whichever loop steps
    the interval. (A DC motor cannot deliver an absurd torque: the next test.)"""
    from snakecpg.sim.coupled import NumericalFault

    s = CoupledSystem(CoupledConfig(motor=MotorConfig(kind=motor)))
    s.native_loop = native
    for _ in range(5):
        s.advance(0.5, 0.5)
    s._gains[0] = bad_gain  # fault injection: the muscle law's K_m
    with pytest.raises(NumericalFault):
        s.advance(0.5, 0.5)


@pytest.mark.parametrize("native", [True, False], ids=["native-loop", "python-loop"])
def test_a_dc_motor_delivers_at_most_its_line_whatever_it_is_asked(native):
    """An absurd eq. (1) torque (K_m 1e6) is asked of a DC motor: it delivers what its torque-speed
    line allows, the state stays finite, and the interval reports the motor saturated."""
    s = CoupledSystem(CoupledConfig(motor=MotorConfig(kind="dc")))
    s.native_loop = native
    for _ in range(5):
        s.advance(0.5, 0.5)
    s._gains[0] = 1e6
    result = s.advance(0.5, 0.5)
    speed = np.abs(s.data.qvel[s.joint_dadr])
    assert np.isfinite(s.data.qpos).all() and result.motor_saturated > 0.5
    assert np.abs(s.torque).max() > 1e4  # what eq. (1) asked for
    # On the line |tau| <= stall (1 + |w| / w_0), plus the joint's damping K_d |w|: with the speeds of
    # this crawl (under 10 rad/s) at most 1.4 x 2.7 + 0.32 x 10 = 7 N m.
    assert speed.max() < 10.0 and np.abs(s.delivered).max() < 7.0


def test_reward_velocity_is_the_head_links_centre():
    """Eq. (9)'s x-dot_1, y-dot_1 are the head link's centre velocity (MuJoCo's own velocity of the
    link's centre of mass, which is its centre), not the front tip's, where the root joints sit."""
    system = CoupledSystem()
    system.reset()
    crawl(system, 0.6, 0.4, 3.0)  # turning: the tip swings relative to the centre
    m, d = system.model, system.data
    mujoco.mj_forward(m, d)
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link_0")
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, head, vel, 0)  # (rot, lin), world frame
    yaw = system.root_yaw_qadr
    centre = head_centre_velocity(
        d.qvel[0], d.qvel[1], d.qpos[yaw], d.qvel[system.root_yaw_dadr], system.cfg.model.link_length_m / 2
    )
    assert centre == pytest.approx(tuple(vel[3:5]), abs=1e-9)
    assert np.hypot(*(d.qvel[0:2] - vel[3:5])) > 1e-3  # the tip's velocity is another


@pytest.mark.parametrize("target_deg", [0.0, 180.0])
def test_off_target_speed_is_lateral_toward_the_target_and_whole_away_from_it(target_deg):
    """The lateral term of the off-target reward (``learner.reward_off_target_speed``) is the head's
    |(min(x-dot_1, 0), y-dot_1)| per physics step: crawling toward the target it is eq. (9)'s |y-dot_1|
    (up to the instants within a gait cycle when the head slips back), crawling away from it at least
    the backward speed and at most backward plus lateral."""
    system = CoupledSystem()
    system.reset(heading_rad=0.0, target_heading_rad=math.radians(target_deg))
    crawl(system, 0.5, 0.5, 5.0)
    along, across, off = [], [], []
    for _ in range(50):
        r = system.advance(0.5, 0.5)
        along.append(r.head_velocity_along_mps)
        across.append(r.head_speed_across_abs_mps)
        off.append(r.head_speed_off_target_mps)
    along, across, off = (np.array(v) for v in (along, across, off))
    assert np.all(off >= across - 1e-12)
    if target_deg == 0.0:
        assert along.mean() > 0.5  # measured 1.28 m/s at friction 1
        assert off.mean() == pytest.approx(across.mean(), rel=0.05)
    else:
        assert along.mean() < -0.5
        assert np.all(off >= np.abs(along) - 1e-12) and np.all(off <= np.abs(along) + across + 1e-12)


LIMITED_PLANT = CoupledConfig(
    model=SnakeModelConfig(wheel_rolling_resistance=0.01),
    motor=MotorConfig(kind="dc", stall_torque_nm=0.5, lag_s=0.02),  # weak enough to bind
)


@pytest.mark.parametrize("cfg", [CoupledConfig(), LIMITED_PLANT], ids=["ideal", "limited"])
def test_the_native_interval_loop_is_the_python_loop_bit_for_bit(cfg):
    """advance() steps a control interval in one numba call that calls MuJoCo's C mj_step; stepped
    from Python instead (one kernel and one mj_step call per physics step), every state variable and
    every interval result is the same to the last bit: drives that vary, a turn, a friction change;
    with ideal motors, and with lagged motors that bind on wheels that roll with loss."""
    from snakecpg.sim.coupled import NATIVE_MJ_STEP

    assert NATIVE_MJ_STEP, "MuJoCo's C library could not be linked: the fast loop is not in use"
    traces = []
    for native in (True, False):
        s = CoupledSystem(cfg)
        assert s.native_loop is True
        s.native_loop = native
        s.reset(heading_rad=0.4, target_heading_rad=0.1)
        rng = np.random.default_rng(3)
        rows = []
        for k in range(60):
            if k == 30:
                s.set_friction(0.1)
            r = s.advance(*(0.5 + 0.1 * rng.standard_normal(2)))
            rows.append(
                np.concatenate(
                    [
                        s.data.qpos,
                        s.data.qvel,
                        s.data.ctrl,
                        s.cpg_state.ravel(),
                        s.motoneurons().ravel(),
                        s.torque,
                        s.delivered,
                        s.data.act,
                        [r.head_velocity_along_mps, r.head_speed_across_abs_mps, r.torque_sq_sum],
                        [r.motor_saturated],
                        [r.head_speed_off_target_mps, s.time_s, s.data.time],
                    ]
                )
            )
        traces.append(np.array(rows))
    assert np.isfinite(traces[0]).all()
    assert np.ptp(traces[0][:, 0]) > 0.05  # the snake really moved
    assert traces[0].tobytes() == traces[1].tobytes()


def test_the_kernels_arguments_are_the_systems_own_arrays():
    """advance() hands the compiled step one KernelArgs built at construction: its arrays are the
    system's (a write into system._gains, as the fault tests do, reaches eq. (1)); a new target
    heading replaces only the target's cos and sin, and reset keeps every array."""
    s = CoupledSystem(CoupledConfig(motor=MotorConfig(kind="ideal")))  # ctrl is eq. (1)'s torque
    args = s._kernel_args
    assert args.gains is s._gains and args.torque is s.torque and args.cpg_state is s.cpg_state
    assert np.shares_memory(args.qpos, s.data.qpos) and np.shares_memory(args.ctrl, s.data.ctrl)
    assert np.shares_memory(args.qvel, s.data.qvel)
    s.reset(heading_rad=0.2, target_heading_rad=math.radians(90))
    new = s._kernel_args
    assert (new.target_cos, new.target_sin) == (float(np.cos(math.radians(90))), 1.0)
    assert all(a is b for a, b in zip(new, args, strict=True) if isinstance(a, np.ndarray))
    s.advance(0.5, 0.5)
    assert np.array_equal(s._kernel_args.ctrl, -s.torque) and np.any(s.torque != 0.0)
