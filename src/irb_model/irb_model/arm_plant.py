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

        _KERNELS = (arm_kernels.plant_constants, arm_kernels.rk4_arm, arm_kernels.tree_arrays)
    return _KERNELS


class ArmPlant:
    """q'' = forward_dynamics(q, q', tau + tau_stop(q, q')) for every joint of `arm`."""

    def __init__(self, arm: ArmModel, end_stops: bool = True, tool_frame: str = 'tool0') -> None:
        self.arm = self.empty_arm = arm
        self.load: LoadData | None = None
        self._tool_force = np.zeros(3)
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

    @property
    def tool_force(self) -> np.ndarray:
        """The process force [N] in base_link axes at the tool frame's origin (zero: none)."""
        return self._tool_force

    @tool_force.setter
    def tool_force(self, force: np.ndarray) -> None:
        force = np.array(force, dtype=float).reshape(3)
        if force.any() and not 0 <= self.tool_frame < self.arm.model.nframes:
            raise InputError(f'{self.arm.name or "the arm"} has no tool frame to apply a tool force at')
        self._tool_force = force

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

    def compiled_arguments(self) -> tuple | None:
        """The plant's arguments of irb_model.arm_kernels.rk4_arm after (q, qd, tau, dt), for this arm and its
        load, or None where the compiled step does not apply (a coupled armature, which the articulated-body
        algorithm cannot take, or a joint other than a one-dof revolute one)."""
        if not self._fast:
            return None
        if self._kernel_for is not self.arm:  # the constants of this arm (a payload attached swaps the arm)
            plant_constants, _, tree_arrays = _kernels()
            drives = self.arm.drives
            tree = tree_arrays(self.arm.model, self.tool_frame)
            self._kernel = () if tree is None else (
                plant_constants(self.lower, self.upper, self.stiffness, self.damping, drives),
                np.ascontiguousarray(drives.coupling, dtype=float), int(self.end_stops) | (2 if drives._coupled else 0),
                *tree)
            self._kernel_for = self.arm
        return (*self._kernel, self._tool_force) if self._kernel else None

    def rk4(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """One RK4 step (irb_model.integrator.rk4_step of `acceleration`) as one compiled call
        (irb_model.arm_kernels.rk4_arm: the rigid body, the drives' friction, the end stops and the tool force);
        None where it does not apply (compiled_arguments): the caller integrates `acceleration` then."""
        arguments = self.compiled_arguments()
        return None if arguments is None else _kernels()[1](q, qd, tau, dt, *arguments)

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
