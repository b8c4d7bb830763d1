"""The whole arm as a `Plant` (irb_model.integrator): forward dynamics plus stiff, damped end stops, and the
reduction of the arm to the thesis's one-joint model (eq. 3.11).

End stops: beyond a working-range limit, joint i gets tau_stop = -k_i (q_i - limit_i) - c_i qd_i with
k_i = (2 pi f_s)^2 M_ii(0) and c_i = 2 (2 pi f_s) M_ii(0), a critically damped stop at f_s = 50 Hz (so RK4
at 1 kHz stays stable: omega dt = 0.31). A joint never passes its stop by more than its kinetic energy allows.

Process loads (the scenarios of irb_control.arm_scenarios): `tool_force` [N], a force in base_link axes at the
origin of `tool_frame`, enters as tau_ext = J_v(q)^T F (virtual work; J_v the linear rows of the frame Jacobian,
recomputed at every RK4 stage while the force is non-zero); `attach(load)` puts a rigid payload at the flange
from the next step on (the plant's model becomes arm.with_payload(load)), `attach(None)` releases it.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from irb_model.arm import ArmModel, LoadData
from irb_model.errors import InputError
from irb_model.params import STANDARD_GRAVITY, Joint6Params

END_STOP_FREQUENCY = 50.0  # Hz
_KERNELS: tuple = ()


def _kernels() -> tuple:
    """irb_model.arm_kernels' functions, imported on the first compiled step, not with this module: numba's import
    and its cache cost a process about a second, which the joint-6 simulator and nodes that never step an arm
    need not pay."""
    global _KERNELS
    if not _KERNELS:
        from irb_model import arm_kernels

        _KERNELS = (arm_kernels.combined, arm_kernels.next_stage, arm_kernels.plant_constants,
                    arm_kernels.stage_torque)
    return _KERNELS


class ArmPlant:
    """q'' = forward_dynamics(q, q', tau + tau_stop(q, q')) for every joint of `arm`."""

    def __init__(self, arm: ArmModel, end_stops: bool = True, tool_frame: str = 'tool0') -> None:
        self.arm = self.empty_arm = arm
        self.load: LoadData | None = None
        self.tool_force = np.zeros(3)
        self.tool_frame = arm.model.getFrameId(tool_frame)
        self.joint_names = arm.joint_names
        omega = 2.0 * math.pi * END_STOP_FREQUENCY
        inertia = np.diag(arm.mass_matrix(np.zeros(arm.n)))
        self.stiffness = omega**2 * inertia
        self.damping = 2.0 * omega * inertia
        self.lower, self.upper = arm.limits['lower'], arm.limits['upper']
        self.end_stops = end_stops
        # The per-step path below calls Pinocchio's aba directly when the armature is diagonal (it is then in the
        # model): every numpy call costs about a microsecond, as much as aba itself.
        self._fast = arm.has_diagonal_armature
        self._middle, self._half_range = (self.upper + self.lower) / 2, (self.upper - self.lower) / 2
        self._kernel_for: ArmModel | None = None  # the arm whose constants _kernel holds (rk4)
        self._kernel: tuple = ()

    def stop_torque(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """tau_stop [N m] (zero inside the working range)."""
        beyond = np.minimum(q - self.lower, 0.0) + np.maximum(q - self.upper, 0.0)
        return np.where(beyond != 0.0, -self.stiffness * beyond - self.damping * qd, 0.0)

    def at_stops(self, q: np.ndarray) -> list[str]:
        """The joints beyond a working-range limit."""
        return [name for name, a, low, high in zip(self.joint_names, q, self.lower, self.upper, strict=True)
                if not low <= a <= high]

    def attach(self, load: LoadData | None) -> None:
        """Carry `load` rigidly at its frame from now on (None: release what is carried)."""
        self.load = load
        self.arm = self.empty_arm.with_payload(load)
        self._fast = self.arm.has_diagonal_armature

    def external_torque(self, q: np.ndarray) -> np.ndarray:
        """tau_ext = J_v(q)^T tool_force [N m]."""
        jacobian = pin.computeFrameJacobian(self.arm.model, self.arm.data, q, self.tool_frame,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return jacobian[:3].T @ self.tool_force

    def acceleration(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if self.tool_force.any():
            tau = tau + self.external_torque(q)
        if self.end_stops and (np.abs(q - self._middle) > self._half_range).any():
            tau = tau + self.stop_torque(q, qd)
        if not self._fast:
            return self.arm.forward_dynamics(q, qd, tau)
        return pin.aba(self.arm.model, self.arm.data, q, qd, tau - self.arm.drives.friction(qd))

    def rk4(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """One RK4 step (irb_model.integrator.rk4_step of `acceleration`) with the compiled friction, end stops and
        stage arithmetic of irb_model.arm_kernels around Pinocchio's aba; None where that path does not apply (a
        tool force, whose Jacobian enters every stage, or a coupled armature that aba cannot take): the caller
        integrates `acceleration` then."""
        if not self._fast or self.tool_force.any():
            return None
        combined, next_stage, plant_constants, stage_torque = _kernels()
        model, data = self.arm.model, self.arm.data
        if self._kernel_for is not self.arm:  # the constants of this arm (a payload attached swaps the arm)
            drives = self.arm.drives
            self._kernel = (plant_constants(self.lower, self.upper, self.stiffness, self.damping, drives),
                            np.ascontiguousarray(drives.coupling, dtype=float),
                            int(self.end_stops) | (2 if drives._coupled else 0))
            self._kernel_for = self.arm
        constants = self._kernel
        half = 0.5 * dt
        a1 = pin.aba(model, data, q, qd, stage_torque(q, qd, tau, *constants))
        q2, v2, tau2 = next_stage(q, qd, qd, a1, half, tau, *constants)
        a2 = pin.aba(model, data, q2, v2, tau2)
        q3, v3, tau3 = next_stage(q, qd, v2, a2, half, tau, *constants)
        a3 = pin.aba(model, data, q3, v3, tau3)
        q4, v4, tau4 = next_stage(q, qd, v3, a3, dt, tau, *constants)
        a4 = pin.aba(model, data, q4, v4, tau4)
        return combined(q, qd, v2, v3, v4, a1, a2, a3, a4, dt)

    def advance(self, dt: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """No internal processes."""


def joint6_parameters(arm: ArmModel, g: float = STANDARD_GRAVITY) -> Joint6Params:
    """(k1, k2, k3, k4, ku) of eq. 3.11 for the last joint of a six-axis ABB arm with q1..q5 = 0.

    At q1..q5 = 0 joint 6 turns about link_6's x axis, which is horizontal. With J the inertia about that axis
    (link_6 and what it carries, plus the armature), m and (c_y, c_z) the mass and centre of mass of that body
    in link_6's frame and Fc, Fv its friction, the arm's equation for joint 6 is
        J q'' = u - Fc sign(q') - Fv q' - m g (c_y cos q - c_z sin q),
    which is eq. 3.11 with k1 = Fc/J, k2 = Fv/J, k3 = -m c_z/J (the thesis's l_mx = -c_z: its x points down at
    q6 = 0), k4 = m c_y/J and ku = 1/J (eq. 3.6-3.10). Stribeck friction is not in eq. 3.11 (set it to zero).
    """
    model = arm.model
    joint = model.getJointId(arm.joint_names[-1])
    inertia = model.inertias[joint]
    mass, com = inertia.mass, inertia.lever
    axis_inertia = float(arm.mass_matrix(np.zeros(arm.n))[-1, -1])  # I_xx about the axis + armature
    gravity = -float(model.gravity.linear[2])
    if not math.isclose(gravity, g, rel_tol=1e-12) or np.any(model.gravity.linear[:2] != 0.0):
        raise InputError(f'eq. 3.11 assumes gravity (0, 0, -{g}); the model has {model.gravity.linear.tolist()}')
    drives = arm.drives
    return Joint6Params(float(drives.coulomb[-1]) / axis_inertia, float(drives.viscous[-1]) / axis_inertia,
                        -mass * float(com[2]) / axis_inertia, mass * float(com[1]) / axis_inertia,
                        1.0 / axis_inertia, g)
