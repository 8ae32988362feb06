"""The compiled inner loop of the CPG-coupled system (numba): one physics step of CPG + eq. (1).

:func:`coupled_step` advances the CPG by its substeps, applies the muscle law eq. (1) to the MuJoCo
motors and adds the interval's terms of reward eq. (9) to an accumulator (indices ``ACC_*``).
:func:`interval_native` runs a whole control interval, :func:`coupled_step` then MuJoCo's C
``mj_step`` per physics step, in one compiled call where MuJoCo's library can be linked
(:data:`NATIVE_MJ_STEP`). :class:`snakecpg.sim.coupled.CoupledSystem` owns the state these work on.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import mujoco
import numba
import numpy as np
from llvmlite import binding as llvm_binding
from numba import types as nb_types

from snakecpg.sim import cpg as cpg_mod
from snakecpg.sim.floor import wheel_frictions

# Indices into the per-interval accumulator filled by the compiled step.
ACC_HEAD_VX, ACC_HEAD_ABS_VY, ACC_TAU_SQ, ACC_HEAD_OFF, ACC_STEPS = range(5)


@numba.njit(cache=True, nogil=True)
def head_centre_velocity(
    vx_tip: float, vy_tip: float, yaw_rad: float, omega_rad_s: float, half_length_m: float
) -> tuple[float, float]:
    """World velocity (m/s) of the head link's centre, eq. (9)'s x-dot_1, y-dot_1, from the velocity
    of its front tip (where the root joints sit, qvel[0:2]) and the head's yaw rate: the centre lies
    ``half_length_m`` behind the tip along the link, so v_c = v_tip + omega z x r."""
    return (
        vx_tip + omega_rad_s * half_length_m * math.sin(yaw_rad),
        vy_tip - omega_rad_s * half_length_m * math.cos(yaw_rad),
    )


@numba.njit(cache=True, nogil=True)
def coupled_step(
    state: np.ndarray,
    u: np.ndarray,
    csum: np.ndarray,
    drive_left: float,
    drive_right: float,
    decay_d: np.ndarray,
    decay_a: np.ndarray,
    inv_count: np.ndarray,
    extra_drive: np.ndarray,
    reach: int,
    substeps: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    joint_qadr: np.ndarray,
    joint_dadr: np.ndarray,
    joint_segment: np.ndarray,
    gains: np.ndarray,
    ctrl: np.ndarray,
    torque: np.ndarray,
    acc: np.ndarray,
    target_cos: float,
    target_sin: float,
    yaw_qadr: int,
    yaw_dadr: int,
    head_half_m: float,
) -> None:
    """One physics step's worth of CPG + muscle law: advance the CPG, write the motor controls.

    Also accumulates, for the interval, the terms of reward eq. (9): sum_i tau_i^2 and the velocity
    of the head link's centre in the target frame. qvel[0:2] is the world velocity of the head link's
    origin, its front tip (the root slides there); the centre lies ``head_half_m`` behind it along the
    link, so it moves at v + omega x r.
    """
    for _ in range(substeps):
        cpg_mod.step(state, u, csum, drive_left, drive_right, decay_d, decay_a, inv_count, extra_drive, reach)
    # u now holds the outputs at the start of the last CPG step (one CPG step, <= 2 ms, old):
    # recomputing them would double the CPG's cost for no measurable difference.
    k_m = gains[0]
    k_s = gains[1]
    s_tonic = gains[2]
    k_d = gains[3]
    joint_damping = gains[4]
    tau_sq = 0.0
    for j in range(joint_qadr.shape[0]):
        seg = joint_segment[j]
        mn_l = u[seg, 0, 3]
        mn_r = u[seg, 1, 3]
        q = qpos[joint_qadr[j]]
        dq = qvel[joint_dadr[j]]
        tau = k_m * (mn_l - mn_r) + k_s * (mn_l + mn_r + s_tonic) * q + k_d * dq  # eq. (1)
        torque[j] = tau
        ctrl[j] = -tau
        # The muscle's whole torque, for the reward: with the damping MuJoCo applies at the joint.
        tau_muscle = tau + joint_damping * dq
        tau_sq += tau_muscle * tau_muscle
    vx, vy = head_centre_velocity(qvel[0], qvel[1], qpos[yaw_qadr], qvel[yaw_dadr], head_half_m)
    along = vx * target_cos + vy * target_sin
    across = -vx * target_sin + vy * target_cos
    acc[ACC_HEAD_VX] += along
    acc[ACC_HEAD_ABS_VY] += abs(across)
    backward = min(along, 0.0)
    acc[ACC_HEAD_OFF] += math.sqrt(backward * backward + across * across)
    acc[ACC_TAU_SQ] += tau_sq
    acc[ACC_STEPS] += 1.0


def _register_native_mj_step() -> bool:
    """Make MuJoCo's C ``mj_step(const mjModel*, mjData*)`` callable from numba kernels.

    The library the ``mujoco`` package loaded is opened again (the same loaded copy) and its
    ``mj_step`` registered under that name with LLVM, so a kernel that calls :data:`_MJ_STEP` links
    against it by name, and numba can still cache the kernel. False where that is not possible (no
    library file where the package keeps it, or a binding without ``_address``): the control
    interval is then stepped from Python, with the same results.
    """
    folder = os.path.dirname(mujoco.__file__)
    names = [
        n
        for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll")
        for n in glob.glob(os.path.join(folder, pattern))
    ]
    if not names or not hasattr(mujoco.MjData, "_address"):
        return False
    try:
        lib = ctypes.CDLL(sorted(names)[0])
        llvm_binding.add_symbol("mj_step", ctypes.cast(lib.mj_step, ctypes.c_void_p).value)
    except (OSError, AttributeError):
        return False
    return True


NATIVE_MJ_STEP = _register_native_mj_step()
"""Whether :class:`snakecpg.sim.coupled.CoupledSystem` steps a whole control interval in one numba call (see
:func:`_register_native_mj_step`)."""
_MJ_STEP = nb_types.ExternalFunction("mj_step", nb_types.void(nb_types.uintp, nb_types.uintp))


@numba.njit(cache=True, nogil=True)
def interval_native(n_steps: int, model_address: int, data_address: int, *step_args) -> None:
    """A whole control interval: ``n_steps`` times :func:`coupled_step` (on ``step_args``, its
    arguments) then MuJoCo's ``mj_step``, the very loop :meth:`snakecpg.sim.coupled.CoupledSystem.advance`
    runs from Python otherwise, without two Python calls per physics step (5-7 % of the training
    loop's time).
    The ``qpos``, ``qvel`` and ``ctrl`` among ``step_args`` are views into the ``mjData`` at
    ``data_address``, so mj_step's writes are what the next step reads."""
    for _ in range(n_steps):
        coupled_step(*step_args)
        _MJ_STEP(model_address, data_address)


@numba.njit(cache=True, nogil=True)
def interval_native_floor(
    n_steps: int,
    model_address: int,
    data_address: int,
    table: np.ndarray,
    wheel_geoms: np.ndarray,
    geom_xpos: np.ndarray,
    geom_friction: np.ndarray,
    base_friction: float,
    wheel_cache: np.ndarray,
    *step_args,
) -> None:
    """:func:`interval_native` on a floor with patches: before each ``mj_step``, every wheel's
    friction is written from the floor under it (:func:`snakecpg.sim.floor.wheel_frictions`; ``table`` is
    :func:`snakecpg.sim.floor.patch_table`'s, ``geom_xpos`` and ``geom_friction`` views into the same mjData
    and mjModel; ``wheel_cache`` :func:`snakecpg.sim.floor.new_wheel_cache`'s)."""
    for _ in range(n_steps):
        coupled_step(*step_args)
        wheel_frictions(table, wheel_geoms, geom_xpos, geom_friction, base_friction, wheel_cache)
        _MJ_STEP(model_address, data_address)
