"""The joints' motors: ideal torque sources, or DC gear motors with a torque-speed line and a lag.

A **DC gear motor** driven by a current controller delivers the torque it is asked for until its
supply voltage runs out. With the voltage at its limit the torque lies on the motor's linear
torque-speed line, so at joint speed w (rad/s, the motor's own sign) the deliverable torque is::

    tau_stall (-1 - w / w_0)  <=  tau  <=  tau_stall (1 - w / w_0)

(tau_stall the stall torque, w_0 the no-load speed, both at the supply voltage). The torque asked of it
is eq. (1)'s whole torque, its damping term K_d dq/dt included. In MuJoCo that damping stays the yaw
joint's ``damping`` (integrated implicitly, as for the ideal motor) and the motor is a ``<general>``
actuator whose control is the normalised voltage v in [-1, 1] (``ctrlrange``) and whose force is
``tau_stall v - (tau_stall / w_0 - K_d) w``, so that with the joint's damping the joint receives
``tau_stall (v - w / w_0)`` (a fixed gain and an affine bias: the back-EMF term is integrated
implicitly too). The controller asks for ``v = tau / tau_stall + w / w_0``, clipped to [-1, 1]. A
first-order lag of time constant ``lag_s`` on v (``dyntype="filterexact"``) stands for the drive's
electrical and control delay. Values and sources: docs/design-choices.md#motors-and-rolling-loss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MOTOR_KINDS = ("ideal", "dc")

XL430_STALL_TORQUE_NM = 1.4
"""ROBOTIS Dynamixel XL430-W250's stall torque at 11.1 V, its recommended supply (N m; maker's
e-Manual)."""
XL430_NO_LOAD_SPEED_RAD_S = 57.0 * 2.0 * math.pi / 60.0
"""The XL430-W250's no-load speed at 11.1 V: 57 rev/min (rad/s; maker's e-Manual)."""


@dataclass(frozen=True)
class MotorConfig:
    """The motor of every yaw joint (docs/design-choices.md#motors-and-rolling-loss). Torques in N m,
    speeds in rad/s at the joint (after the gearbox)."""

    kind: str = "ideal"
    """What drives each joint: "ideal", eq. (1)'s torque applied as it is (a torque source, no limit,
    no lag), or "dc", a DC gear motor under a current controller, with the torque-speed line and the
    lag below (the faithful plant's, ``configs/faithful-plant.toml``)."""
    stall_torque_nm: float = XL430_STALL_TORQUE_NM
    """Stall torque at the supply voltage (N m); "dc" only. Default: a Dynamixel XL430-W250 at 11.1 V."""
    no_load_speed_rad_s: float = XL430_NO_LOAD_SPEED_RAD_S
    """No-load speed at the supply voltage (rad/s); "dc" only. Default: the XL430-W250 at 11.1 V (57 rpm)."""
    lag_s: float = 0.0
    """Time constant of a first-order lag on the motor's voltage command (s; 0: none); "dc" only."""

    def __post_init__(self) -> None:
        if self.kind not in MOTOR_KINDS:
            raise ValueError(f"kind: must be one of {', '.join(MOTOR_KINDS)}, got {self.kind!r}")
        for name in ("stall_torque_nm", "no_load_speed_rad_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name}: must be a positive finite number, got {value!r}")
        if not (0.0 <= self.lag_s <= 1.0):
            raise ValueError(f"lag_s: must be in [0, 1] s, got {self.lag_s!r}")

    @property
    def limited(self) -> bool:
        """Whether the motor has limits (a "dc" motor)."""
        return self.kind == "dc"

    def gains(self) -> tuple[float, float, float]:
        """(limited 1.0 or 0.0, stall torque N m, no-load speed rad/s): the compiled step's motor
        constants (:class:`snakecpg.sim.coupled_kernel.KernelArgs`' ``gains``)."""
        return (1.0 if self.limited else 0.0, self.stall_torque_nm, self.no_load_speed_rad_s)

    def torque_range(self, speed_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) torque (N m) the motor can deliver at joint speeds ``speed_rad_s``, in
        the speed's sign convention (infinite for an "ideal" motor)."""
        w = np.asarray(speed_rad_s, dtype=float)
        if not self.limited:
            return np.full(w.shape, -np.inf), np.full(w.shape, np.inf)
        slope = w / self.no_load_speed_rad_s
        return self.stall_torque_nm * (-1.0 - slope), self.stall_torque_nm * (1.0 - slope)

    def actuator_xml(self, index: int, joint_damping: float) -> str:
        """The MJCF of joint ``index``'s motor (``motor_{index}`` on ``joint_{index}``), the joint
        having a ``damping`` of ``joint_damping`` (N m s/rad)."""
        name = f'name="motor_{index}" joint="joint_{index}" gear="1"'
        if not self.limited:
            return f"    <motor {name}/>\n"
        dyn = f'dyntype="filterexact" dynprm="{self.lag_s:.17g}" ' if self.lag_s > 0 else ""
        bias = -self.stall_torque_nm / self.no_load_speed_rad_s + joint_damping
        return (
            f'    <general {name} {dyn}gaintype="fixed" gainprm="{self.stall_torque_nm:.17g}" '
            f'biastype="affine" biasprm="0 0 {bias:.17g}" ctrlrange="-1 1"/>\n'
        )
