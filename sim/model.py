"""The wheeled snake robot as a MuJoCo model, built in code from a dataclass of dimensions.

Geometry (paper Sec. 2.1, Fig. 1; the sizes are our choice, docs/design-choices.md#link-and-wheel-dimensions):

* ``n_links`` rigid links in a row along the body axis, link 0 is the head. In the straight pose the
  head points along the body's local +x and the tail extends toward -x.
* Link ``i`` and link ``i + 1`` are connected by a hinge about the vertical axis (``joint_i``) placed
  at the rear end of link ``i``; each hinge has a torque motor (``motor_i``).
* Every link carries two passive wheels (``wheel_i_left`` at +y, ``wheel_i_right`` at -y) on hinges
  about the link's lateral axis, so a link rolls freely along its axis and must slide to move sideways:
  the anisotropic friction that makes serpentine crawling possible (Hirose).
* The head is attached to the world by a planar root: slide joints along world x, y and z and a yaw
  hinge about z. Roll and pitch are removed (the narrow wheel track makes a free root rock, and at low
  friction chaotic); the z slide keeps the wheels resting on the floor under gravity.
* Wheels are short capsules along the axle (see ``wheel_width_m``). A "cambered" wheel (the default,
  ``wheel_model``) is tilted a little about the rolling direction so that one end alone touches: one
  contact per wheel, 20 in all; a "capsule" wheel lies flat and touches with both ends, 40 in all.
  Only the wheels collide with the floor. The floor has a higher contact ``priority`` than the
  wheels, so its friction coefficient alone sets the contact friction (MuJoCo combines
  equal-priority geoms with max()), and writing ``model.geom_friction[floor, 0]`` takes effect at
  the next step; ranking the wheels above the floor instead gives each wheel a friction of its own
  (``model.geom_friction[wheel]``, read at every step).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from snakecpg.sim.motor import MotorConfig

WHEEL_MODELS = ("capsule", "cambered")
GRAVITY_MPS2 = 9.81
"""Gravity's acceleration in the model (m/s^2, along -z)."""


@dataclass(frozen=True)
class SnakeModelConfig:
    """Dimensions and numerics of the snake model. Units are SI (m, kg, s, rad)."""

    n_links: int = 10
    """Number of rigid links (paper: 10); the joints are ``n_links - 1``."""
    link_length_m: float = 0.1
    """Length of one link along the body axis (m), also the distance between neighbouring joints
    (docs/design-choices.md#link-and-wheel-dimensions)."""
    link_radius_m: float = 0.015
    """Radius of the capsule drawn for a link (m; for its look and inertia only: links do not collide)."""
    link_mass_kg: float = 0.2
    """Mass of one link without its wheels (kg)."""
    wheel_radius_m: float = 0.025
    """Wheel radius (m)."""
    wheel_width_m: float = 0.006
    """Length of the cylindrical part of each wheel, a capsule whose axis lies along the axle (m), so
    that the contact frame follows the axle whatever the heading
    (docs/design-choices.md#capsule-wheels-and-the-friction-cone)."""
    wheel_mass_kg: float = 0.01
    """Mass of one wheel (kg)."""
    wheel_track_half_m: float = 0.028
    """Lateral distance of each wheel centre from the link's axis (m)."""
    wheel_position: float = 0.5
    """Where each link's axle sits, as a fraction of the link length behind its front end (0.5: the
    link's centre)."""
    wheel_armature: float = 1e-5
    """Rotor inertia added to each wheel hinge (kg m^2); keeps the wheel spin well conditioned."""
    wheel_rolling_resistance: float = 0.0
    """Rolling-resistance coefficient C_rr of a wheel on the floor (rolling drag per unit of normal
    load, dimensionless; 0: the wheels roll without loss; the faithful plant's 0.01 is a hard polymer
    wheel on a smooth hard floor). Each wheel hinge resists its spin with a
    dry friction (``frictionloss``) of C_rr x the wheel's static load x its radius (N m), whatever
    the floor's sliding friction (docs/design-choices.md#motors-and-rolling-loss)."""
    joint_range_rad: float = 1.5707963267948966
    """Symmetric limit of each yaw joint (rad; +-90 deg)."""
    joint_damping: float = 0.32
    """Damping of the yaw joints (N m s/rad): eq. (1)'s K_d dq/dt term, integrated implicitly by
    MuJoCo (docs/design-choices.md#joint-damping)."""
    joint_armature: float = 1e-4
    """Rotor inertia added to each yaw joint (kg m^2)."""
    timestep_s: float = 0.004
    """Physics timestep (s) of MuJoCo's implicitfast integrator (docs/design-choices.md#physics-timestep)."""
    friction: float = 1.0
    """Initial Coulomb friction coefficient between wheels and floor."""
    friction_cone: str = "pyramidal"
    """MuJoCo's friction cone, "pyramidal" or "elliptic"
    (docs/design-choices.md#capsule-wheels-and-the-friction-cone)."""
    wheel_model: str = "cambered"
    """How a wheel meets the floor: "capsule", the capsule's axis along the axle, both of its ends
    touching (two contacts per wheel, 3 mm either side of the wheel's centre); "cambered", the same
    capsule tilted by ``wheel_camber_deg`` about the rolling direction, spinning about its own axis and
    touching with one end under the wheel's centre (one contact per wheel), with the same mass,
    centre of mass and inertia (docs/design-choices.md#one-contact-per-wheel)."""
    wheel_camber_deg: float = 10.0
    """Tilt of a "cambered" wheel's axle about the rolling direction (deg): its outer end is this
    much higher (the other end alone touches); unused by "capsule" wheels."""

    def __post_init__(self) -> None:
        if self.wheel_model not in WHEEL_MODELS:
            raise ValueError(
                f"wheel_model: must be one of {', '.join(WHEEL_MODELS)}, got {self.wheel_model!r}"
            )
        if not 0.5 <= self.wheel_camber_deg <= 20.0:
            raise ValueError(f"wheel_camber_deg: must be in [0.5, 20], got {self.wheel_camber_deg!r}")
        if self.friction_cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"friction_cone: must be 'elliptic' or 'pyramidal', got {self.friction_cone!r}")
        if self.n_links < 2:
            raise ValueError(f"n_links: must be at least 2, got {self.n_links}")
        for name in (
            "link_length_m",
            "link_radius_m",
            "link_mass_kg",
            "wheel_radius_m",
            "wheel_mass_kg",
            "wheel_track_half_m",
            "wheel_width_m",
            "timestep_s",
            "friction",
        ):
            value = getattr(self, name)
            if not (value > 0 and value < float("inf")):
                raise ValueError(f"{name}: must be a positive finite number, got {value!r}")
        if not 0.0 <= self.wheel_position <= 1.0:
            raise ValueError(f"wheel_position: must be in [0, 1], got {self.wheel_position!r}")
        if not 0.0 <= self.wheel_rolling_resistance <= 0.5:
            raise ValueError(
                f"wheel_rolling_resistance: must be in [0, 0.5], got {self.wheel_rolling_resistance!r}"
            )

    @property
    def wheel_load_n(self) -> float:
        """Static normal load on one wheel (N): the robot's weight shared by its 2 n_links wheels."""
        return (self.link_mass_kg + 2.0 * self.wheel_mass_kg) * GRAVITY_MPS2 / 2.0

    @property
    def wheel_rolling_torque_nm(self) -> float:
        """The dry friction of each wheel hinge (N m): C_rr x :attr:`wheel_load_n` x the wheel radius."""
        return self.wheel_rolling_resistance * self.wheel_load_n * self.wheel_radius_m


def build_mjcf(cfg: SnakeModelConfig, motor: MotorConfig | None = None) -> str:
    """Return the MJCF XML of the snake described by ``cfg``, its joints driven by ``motor``
    (default: ideal torque sources).

    Bodies are named ``link_0`` (head) … ``link_{n-1}``, joints ``joint_0`` … ``joint_{n-2}`` (joint
    ``i`` connects link ``i`` to link ``i + 1``), motors ``motor_i``, wheel bodies
    ``wheel_{i}_left`` / ``wheel_{i}_right`` and the floor geom ``floor``.
    """
    length = cfg.link_length_m
    axle = length * cfg.wheel_position
    z0 = cfg.wheel_radius_m  # link axis height when the wheels rest on the floor
    joint_range_deg = cfg.joint_range_rad * 180.0 / 3.141592653589793

    def wheels(i: int, indent: str) -> str:
        out = []
        for side, sign in (("left", 1.0), ("right", -1.0)):
            y = sign * cfg.wheel_track_half_m
            out.append(f'{indent}<body name="wheel_{i}_{side}" pos="{-axle:.6g} {y:.6g} 0">\n')
            if cfg.wheel_model == "capsule":
                out.append(
                    f'{indent}  <joint name="wheel_{i}_{side}" type="hinge" axis="0 1 0" '
                    f'armature="{cfg.wheel_armature:.6g}"{_rolling_loss(cfg)}/>\n'
                    f'{indent}  <geom name="wheel_{i}_{side}" class="wheel"/>\n'
                )
            else:
                out.append(_cambered_wheel(cfg, f"wheel_{i}_{side}", sign, indent + "  "))
            out.append(f"{indent}</body>\n")
        return "".join(out)

    # Nested chain: link i+1 hangs off the rear end of link i.
    body_xml = ""
    closing = ""
    for i in range(cfg.n_links):
        indent = "    " + "  " * i
        if i == 0:
            body_xml += f'{indent}<body name="link_0" pos="0 0 {z0:.6g}">\n'
            body_xml += (
                f'{indent}  <joint name="root_x" type="slide" axis="1 0 0"/>\n'
                f'{indent}  <joint name="root_y" type="slide" axis="0 1 0"/>\n'
                f'{indent}  <joint name="root_z" type="slide" axis="0 0 1"/>\n'
                f'{indent}  <joint name="root_yaw" type="hinge" axis="0 0 1"/>\n'
            )
        else:
            body_xml += f'{indent}<body name="link_{i}" pos="{-length:.6g} 0 0">\n'
            body_xml += f'{indent}  <joint name="joint_{i - 1}" class="yaw" pos="0 0 0"/>\n'
        body_xml += f'{indent}  <geom name="link_{i}" class="link" fromto="0 0 0 {-length:.6g} 0 0"/>\n'
        body_xml += wheels(i, indent + "  ")
        closing = f"{indent}</body>\n" + closing
    body_xml += closing

    motor = motor or MotorConfig()
    actuators = "".join(motor.actuator_xml(i, cfg.joint_damping) for i in range(cfg.n_links - 1))
    extent = max(1.0, cfg.n_links * length)
    return f"""<mujoco model="wheeled_snake">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{cfg.timestep_s:.6g}" integrator="implicitfast" cone="{cfg.friction_cone}"
          gravity="0 0 {-GRAVITY_MPS2:.6g}"/>
  <statistic extent="{extent:.6g}" center="0 0 0"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.8 0.5 0.2 1"/>
    <default class="link">
      <geom type="capsule" size="{cfg.link_radius_m:.6g}" mass="{cfg.link_mass_kg:.6g}"/>
    </default>
    <default class="wheel">
      <geom type="capsule" size="{cfg.wheel_radius_m:.6g}" mass="{cfg.wheel_mass_kg:.6g}"
            fromto="0 {-cfg.wheel_width_m / 2:.6g} 0 0 {cfg.wheel_width_m / 2:.6g} 0"
            contype="1" conaffinity="0" condim="3" rgba="0.2 0.2 0.2 1"/>
    </default>
    <default class="yaw">
      <joint type="hinge" axis="0 0 1" range="{-joint_range_deg:.6g} {joint_range_deg:.6g}"
             damping="{cfg.joint_damping:.6g}" armature="{cfg.joint_armature:.6g}"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1" priority="1"
          friction="{cfg.friction:.6g} 0.005 0.0001"/>
{body_xml}  </worldbody>
  <actuator>
{actuators}  </actuator>
</mujoco>
"""


def _cambered_wheel(cfg: SnakeModelConfig, name: str, sign: float, indent: str) -> str:
    """A "cambered" wheel's hinge, capsule and inertia (inside its body at the wheel's centre).

    The capsule runs from the wheel's centre outward along the tilted axle, so its inner end (the one
    that touches, a sphere of the wheel's radius) spins about its own centre on the hinge axis: the
    wheel rolls with the same radius, straight along the link, and the plane-capsule collider still
    aligns the contact frame with the axle. The body's inertia is the "capsule" wheel's, given
    explicitly (the geom's own would put the centre of mass 3 mm outward)."""
    tilt = np.radians(cfg.wheel_camber_deg)
    axis = np.array([0.0, sign * np.cos(tilt), np.sin(tilt)])
    end = axis * cfg.wheel_width_m
    mass, ixx, iyy, izz = _capsule_wheel_inertia(cfg.wheel_radius_m, cfg.wheel_width_m, cfg.wheel_mass_kg)
    vec = " ".join(f"{v:.17g}" for v in axis)
    tip = " ".join(f"{v:.17g}" for v in end)
    return (
        f'{indent}<inertial pos="0 0 0" mass="{mass:.17g}" diaginertia="{ixx:.17g} {iyy:.17g} {izz:.17g}"/>\n'
        f'{indent}<joint name="{name}" type="hinge" axis="{vec}" armature="{cfg.wheel_armature:.6g}"'
        f"{_rolling_loss(cfg)}/>\n"
        f'{indent}<geom name="{name}" class="wheel" fromto="0 0 0 {tip}"/>\n'
    )


def _rolling_loss(cfg: SnakeModelConfig) -> str:
    """The wheel hinge's ``frictionloss`` attribute (with a leading space), "" for lossless wheels."""
    if cfg.wheel_rolling_resistance == 0.0:
        return ""
    return f' frictionloss="{cfg.wheel_rolling_torque_nm:.17g}"'


@functools.cache
def _capsule_wheel_inertia(radius_m: float, width_m: float, mass_kg: float) -> tuple[float, ...]:
    """(mass kg, Ixx, Iyy, Izz kg m^2) of a "capsule" wheel about its centre, in its body's axes (the
    axle is y), as MuJoCo computes them from the geom."""
    xml = (
        '<mujoco><worldbody><body><joint type="hinge"/>'
        f'<geom type="capsule" size="{radius_m:.6g}" mass="{mass_kg:.6g}" '
        f'fromto="0 {-width_m / 2:.6g} 0 0 {width_m / 2:.6g} 0"/></body></worldbody></mujoco>'
    )
    model = mujoco.MjModel.from_xml_string(xml)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[1])
    full = rot.reshape(3, 3) @ np.diag(model.body_inertia[1]) @ rot.reshape(3, 3).T
    return float(model.body_mass[1]), float(full[0, 0]), float(full[1, 1]), float(full[2, 2])


def body_ids(model: mujoco.MjModel, n_links: int) -> np.ndarray:
    """MuJoCo body ids of the links (head first), then the wheels (left, right per link): the order
    of every pose array in this project."""
    names = [f"link_{i}" for i in range(n_links)]
    names += [f"wheel_{i}_{side}" for i in range(n_links) for side in ("left", "right")]
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in names])


class PoseModel:
    """The snake's kinematics alone: body poses from a logged configuration ``qpos`` (no dynamics).

    One instance per thread (it owns one MjData)."""

    def __init__(self, cfg: SnakeModelConfig) -> None:
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(cfg))
        self.data = mujoco.MjData(self.model)
        self.ids = body_ids(self.model, cfg.n_links)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def poses(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (n, 3) m and quaternions w, x, y, z (n, 4) of the links then the wheels at
        configuration ``qpos`` (copies)."""
        if len(qpos) != self.model.nq:
            raise ValueError(f"qpos has {len(qpos)} values, the model {self.model.nq}")
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.ids].copy(), self.data.xquat[self.ids].copy()
