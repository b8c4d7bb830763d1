"""Compiled pieces of the arm plant's step (ROS-free; numba, compiled on first use and cached on disk).

What ArmPlant.acceleration and rk4_step do around Pinocchio's aba, as loops over the joints instead of a dozen
numpy calls a stage (each costs about a microsecond, as much as aba itself): the drives' friction (irb_model.arm's
Drives.friction: Coulomb with its Stribeck excess and viscous on the motor side through the coupling, plus an
offset), the end stops' torque (irb_model.arm_plant) and the classical Runge-Kutta stage states and combination
(irb_model.integrator.rk4_step). The arithmetic is the numpy path's, in its order; numba's exp is the C library's
where numpy may use its own, so trajectories agree to rounding (test_arm_kernels.py), not always to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LOWER, UPPER, STIFFNESS, DAMPING, COULOMB, EXCESS, INVERSE_VS, VISCOUS, OFFSET = range(9)  # rows of `constants`


def plant_constants(lower: np.ndarray, upper: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                    drives) -> np.ndarray:  # noqa: ANN001 - irb_model.arm.Drives
    """The (9, n) array stage_torque reads (one argument instead of nine: numba checks each argument's type)."""
    return np.ascontiguousarray(np.vstack([lower, upper, stiffness, damping, drives.coulomb, drives._stribeck_excess,
                                           drives._inverse_vs, drives.viscous, drives.offset]), dtype=float)


@njit(cache=True)
def stage_torque(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, constants: np.ndarray, coupling: np.ndarray,
                 flags: int) -> np.ndarray:
    """tau + tau_stop(q, qd) - f(qd): the torque aba gets in one RK4 stage (ArmPlant.acceleration); `constants`
    from plant_constants, `flags` bit 0: end stops on, bit 1: the drives are coupled."""
    n = len(q)
    total = tau.copy()
    if flags & 1:
        beyond_any = False
        for i in range(n):
            if q[i] < constants[LOWER, i] or q[i] > constants[UPPER, i]:
                beyond_any = True
        if beyond_any:
            for i in range(n):
                beyond = min(q[i] - constants[LOWER, i], 0.0) + max(q[i] - constants[UPPER, i], 0.0)
                stop = -constants[STIFFNESS, i] * beyond - constants[DAMPING, i] * qd[i] if beyond != 0.0 else 0.0
                total[i] = total[i] + stop
    coupled = (flags & 2) != 0
    speed = np.empty(n)
    if coupled:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += coupling[i, j] * qd[j]
            speed[i] = s
    else:
        speed[:] = qd
    motor = np.empty(n)
    for i in range(n):
        scaled = speed[i] * constants[INVERSE_VS, i]
        motor[i] = (np.sign(speed[i]) * (constants[COULOMB, i] + constants[EXCESS, i] * np.exp(-scaled * scaled))
                    + constants[VISCOUS, i] * speed[i])
        motor[i] = motor[i] + constants[OFFSET, i]
    if coupled:
        for j in range(n):
            s = 0.0
            for i in range(n):
                s += coupling[i, j] * motor[i]
            total[j] = total[j] - s
    else:
        for i in range(n):
            total[i] = total[i] - motor[i]
    return total


@njit(cache=True)
def next_stage(q: np.ndarray, qd: np.ndarray, v: np.ndarray, a: np.ndarray, h: float, tau: np.ndarray,
               constants: np.ndarray, coupling: np.ndarray, flags: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An RK4 stage's state (q + h v, qd + h a) from the step's start (q, qd), the previous stage's velocity v and
    acceleration a, and the torque aba gets there (stage_torque): one call where the numpy path makes five."""
    q_stage, v_stage = q + h * v, qd + h * a
    return q_stage, v_stage, stage_torque(q_stage, v_stage, tau, constants, coupling, flags)


@njit(cache=True)
def combined(q: np.ndarray, qd: np.ndarray, v2: np.ndarray, v3: np.ndarray, v4: np.ndarray, a1: np.ndarray,
             a2: np.ndarray, a3: np.ndarray, a4: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The RK4 step's end state (irb_model.integrator.rk4_step's last line)."""
    sixth = dt / 6.0
    return q + sixth * (qd + 2.0 * (v2 + v3) + v4), qd + sixth * (a1 + 2.0 * (a2 + a3) + a4)
