"""A serial arm's dynamics on Pinocchio: the rigid body plus the drives (rotor inertia through the transmission,
Coulomb, viscous and Stribeck friction), a payload at the flange and any gravity vector.

Pinocchio's split is kept: `ArmModel` is the constant description (a `pin.Model` and the drive data) and owns one
`pin.Data` workspace; methods with a model-and-data call underneath keep Pinocchio's names where they exist. The
joint-space equation (thesis eq. 2.64 with the drives added):

    tau = M_rb(q) qdd + C(q, qd) qd + g(q) + A qdd + f(qd),
    A = T^T diag(J_m) T,  T = diag(gear) C  (motor angle = T q),
    f_i(qd) = sign(qd_i) (Fc_i + (Fs_i - Fc_i) exp(-(qd_i / vs_i)^2)) + Fv_i qd_i (+ an offset),

with C the Coriolis matrix for which dM/dt - 2C is skew-symmetric (Pinocchio's). A is constant, so it adds no
Coriolis term. Any URDF of a serial arm loads into the same object (`load_urdf`); the drive data comes from the
`<irb_drive>` / `<irb_coupling>` elements irb_model.urdf writes, `<dynamics damping friction>` otherwise.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from irb_model.errors import InputError

STANDARD_GRAVITY_VECTOR = (0.0, 0.0, -9.81)  # m/s^2, floor mounting (the thesis's g = 9.81)


@dataclass(frozen=True)
class Drives:
    """Per-joint drive data (arrays of n) and the transmission matrix (n x n).

    Friction acts at the motors, in joint-equivalent units: motor i turns at w_i = (C qd)_i (C = `coupling`,
    the gear ratio taken out) and its friction torque f_i(w_i) (Coulomb, viscous, Stribeck, offset, all seen at
    joint i) reaches the joints through C^T: f(qd) = C^T f_m(C qd). Without coupling (C = I) this is the
    per-joint f_i(qd_i) of the module docstring; with a coupled wrist a motor's friction loads both joints it
    drives.
    """

    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray        # kg m^2 at the motor shaft
    coulomb: np.ndarray              # N m
    viscous: np.ndarray              # N m s/rad
    stribeck_static: np.ndarray      # N m (breakaway; <= coulomb means no Stribeck effect)
    stribeck_velocity: np.ndarray    # rad/s
    coupling: np.ndarray             # motor angle = diag(gear_ratio) @ coupling @ q
    offset: np.ndarray | None = None  # N m, a constant torque of each drive (None: zero)

    @property
    def armature(self) -> np.ndarray:
        """A = T^T diag(J_m) T, the rotor inertia seen at the joints [kg m^2]."""
        transmission = self.gear_ratio[:, None] * self.coupling
        return transmission.T @ (self.rotor_inertia[:, None] * transmission)

    def __post_init__(self) -> None:
        # Derived once: friction runs in every stage of every integration step.
        if self.offset is None:
            object.__setattr__(self, 'offset', np.zeros(len(self.gear_ratio)))
        object.__setattr__(self, '_stribeck_excess', np.maximum(self.stribeck_static, self.coulomb) - self.coulomb)
        object.__setattr__(self, '_inverse_vs', 1.0 / self.stribeck_velocity)
        object.__setattr__(self, '_coupled', not np.array_equal(self.coupling, np.eye(len(self.gear_ratio))))
        object.__setattr__(self, '_has_offset', bool(np.any(self.offset != 0.0)))

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """f(qd) = C^T f_m(C qd) [N m] (sign(0) = 0): the class docstring."""
        speed = self.coupling @ qd if self._coupled else qd
        scaled = speed * self._inverse_vs
        torque = (np.sign(speed) * (self.coulomb + self._stribeck_excess * np.exp(-scaled * scaled))
                  + self.viscous * speed)
        if self._has_offset:
            torque = torque + self.offset
        return self.coupling.T @ torque if self._coupled else torque


@dataclass(frozen=True)
class LoadData:
    """A rigid body carried at `frame` (default the flange): mass [kg], com [m] and inertia about it [kg m^2]
    in that frame's axes (ABB's "load data")."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # ixx iyy izz ixy ixz iyz
    frame: str = 'flange'

    def spatial_inertia(self) -> pin.Inertia:
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        rotational = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        return pin.Inertia(float(self.mass), np.array(self.com, dtype=float), rotational)


class ArmModel:
    """Dynamics of a serial arm with n revolute joints (use `load_robot` / `load_urdf` to make one)."""

    def __init__(self, model: pin.Model, drives: Drives, urdf_text: str, name: str = '',
                 limits: dict[str, np.ndarray] | None = None) -> None:
        if model.nq != model.nv:
            raise InputError(f'{name}: only revolute/prismatic joints are supported (nq {model.nq} != nv {model.nv})')
        self.model = model
        self.data = model.createData()
        self.drives = drives
        self.name = name
        self._urdf = urdf_text
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self.n = model.nv
        self.limits = limits or {
            'lower': np.array(model.lowerPositionLimit), 'upper': np.array(model.upperPositionLimit),
            'velocity': np.array(model.velocityLimit), 'effort': np.array(model.effortLimit)}
        self._armature = drives.armature
        self._links = self._joint_links()
        self._diagonal_armature = np.allclose(self._armature, np.diag(np.diag(self._armature)))
        if self._diagonal_armature:
            self.model.armature = np.diag(self._armature).copy()

    @property
    def link_names(self) -> tuple[str, ...]:
        """The link each joint moves (its child in the URDF), in joint order."""
        return tuple(child for _, child in self._links)

    @property
    def has_diagonal_armature(self) -> bool:
        """True when the transmission couples no joints: the armature then lives in model.armature (aba, crba)."""
        return self._diagonal_armature

    # -- variants (a model is constant: these return new ones) ---------------------------------------------------
    def with_gravity(self, gravity: Sequence[float]) -> ArmModel:
        """The same arm under another gravity vector [m/s^2] in base_link (wall or ceiling mounting)."""
        model = self.model.copy()
        model.gravity = pin.Motion(np.array(gravity, dtype=float), np.zeros(3))
        return ArmModel(model, self.drives, self._urdf, self.name, self.limits)

    def with_payload(self, payload: LoadData | None) -> ArmModel:
        """The same arm carrying `payload` rigidly at its frame (None: this arm)."""
        if payload is None or payload.mass == 0.0:
            return self
        model = self.model.copy()
        frame = model.frames[self._frame_id(payload.frame)]
        joint = frame.parentJoint
        model.inertias[joint] = model.inertias[joint] + frame.placement.act(payload.spatial_inertia())
        return ArmModel(model, self.drives, self._urdf, self.name, self.limits)

    def with_drives(self, **changes: np.ndarray) -> ArmModel:
        """The same rigid body with other drive data (e.g. friction off: coulomb=np.zeros(n))."""
        return ArmModel(self.model.copy(), replace(self.drives, **changes), self._urdf, self.name, self.limits)

    # -- kinematics ----------------------------------------------------------------------------------------------
    def _frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            known = ', '.join(f.name for f in self.model.frames if f.name != 'universe')
            raise InputError(f'{self.name}: no frame {frame!r} (frames: {known})')
        return self.model.getFrameId(frame)

    def _q(self, q: Sequence[float], what: str = 'q') -> np.ndarray:
        array = np.asarray(q, dtype=float)
        if array.shape != (self.n,):
            raise InputError(f'{what} must have {self.n} values ({", ".join(self.joint_names)}), got {array.shape}')
        return array

    def forward_kinematics(self, q: Sequence[float], frame: str = 'tool0') -> np.ndarray:
        """The 4x4 homogeneous pose of `frame` in base_link [m]."""
        frame_id = self._frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[frame_id].homogeneous.copy()

    def jacobian(self, q: Sequence[float], frame: str = 'tool0') -> np.ndarray:
        """6 x n Jacobian of `frame`: linear velocity of its origin and angular velocity, in base_link axes."""
        frame_id = self._frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), frame_id,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()

    def link_transforms(self, q: Sequence[float]) -> list[tuple[str, str, np.ndarray]]:
        """(parent link, child link, 4x4 pose of the child in the parent) for every moving joint at q: what
        robot_state_publisher puts on /tf."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
        return [(parent, child, self.data.liMi[joint].homogeneous.copy())
                for joint, (parent, child) in enumerate(self._links, start=1)]

    def fixed_transforms(self) -> list[tuple[str, str, np.ndarray]]:
        """(parent link, child link, 4x4) of the fixed joints (flange, tool0): what goes on /tf_static."""
        frames, found = self.model.frames, []
        for frame in frames:
            if frame.type != pin.FrameType.BODY or frame.parentFrame >= len(frames):
                continue
            joint_frame = frames[frame.parentFrame]
            if joint_frame.type != pin.FrameType.FIXED_JOINT:
                continue
            parent = frames[joint_frame.parentFrame]
            if parent.name == 'universe':  # Pinocchio's root, not a link
                continue
            found.append((parent.name, frame.name, (parent.placement.inverse() * frame.placement).homogeneous))
        return found

    def _joint_links(self) -> list[tuple[str, str]]:
        """(parent link, child link) of each joint, from the URDF's body frames."""
        bodies = {}
        for frame in self.model.frames:
            if frame.type == pin.FrameType.BODY and frame.parentJoint not in bodies:
                bodies[frame.parentJoint] = frame.name
        return [(bodies[self.model.parents[j]], bodies[j]) for j in range(1, self.model.njoints)]

    # -- dynamics ------------------------------------------------------------------------------------------------
    def inverse_dynamics(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float],
                         rigid_body_only: bool = False) -> np.ndarray:
        """Joint torques [N m] for q, qd, qdd; `rigid_body_only` leaves out armature and friction (Pinocchio's
        rnea alone)."""
        q, qd, qdd = self._q(q), self._q(qd, 'qd'), self._q(qdd, 'qdd')
        tau = pin.rnea(self.model, self.data, q, qd, qdd).copy()  # includes a diagonal armature (model.armature)
        if self._diagonal_armature:
            return tau - self.model.armature * qdd if rigid_body_only else tau + self.drives.friction(qd)
        return tau if rigid_body_only else tau + self._armature @ qdd + self.drives.friction(qd)

    def mass_matrix(self, q: Sequence[float], rigid_body_only: bool = False) -> np.ndarray:
        """M(q) [kg m^2], symmetric positive definite; with the armature A unless `rigid_body_only`."""
        matrix = pin.crba(self.model, self.data, self._q(q)).copy()
        matrix = np.triu(matrix) + np.triu(matrix, 1).T
        if self._diagonal_armature:
            return matrix - np.diag(self.model.armature) if rigid_body_only else matrix
        return matrix if rigid_body_only else matrix + self._armature

    def coriolis_matrix(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """C(q, qd) with dM/dt - 2C skew-symmetric (Pinocchio's computeCoriolisMatrix)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._q(qd, 'qd')).copy()

    def gravity(self, q: Sequence[float]) -> np.ndarray:
        """g(q) [N m], the torques that hold the arm still."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()

    def gravity_torque(self, q: Sequence[float]) -> np.ndarray:
        """g(q) [N m]: the name every gravity model of the suite shares (irb_model.control.GravityModel)."""
        return self.gravity(q)

    def friction(self, qd: Sequence[float]) -> np.ndarray:
        """The drives' friction torques f(qd) [N m]."""
        return self.drives.friction(self._q(qd, 'qd'))

    def forward_dynamics(self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float]) -> np.ndarray:
        """qdd [rad/s^2] for joint torques tau: the inverse of inverse_dynamics."""
        q, qd, tau = self._q(q), self._q(qd, 'qd'), self._q(tau, 'tau')
        effective = tau - self.drives.friction(qd)
        if self._diagonal_armature:
            return pin.aba(self.model, self.data, q, qd, effective).copy()
        bias = pin.rnea(self.model, self.data, q, qd, np.zeros(self.n))
        return np.linalg.solve(self.mass_matrix(q), effective - bias)

    def energy(self, q: Sequence[float], qd: Sequence[float]) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the rigid body plus the rotors (1/2 qd^T A qd)."""
        q, qd = self._q(q), self._q(qd, 'qd')
        kinetic = pin.computeKineticEnergy(self.model, self.data, q, qd)
        if not self._diagonal_armature:
            kinetic += 0.5 * qd @ self._armature @ qd
        return float(kinetic), float(pin.computePotentialEnergy(self.model, self.data, q))

    # -- parameters ----------------------------------------------------------------------------------------------
    def regressor(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> np.ndarray:
        """n x 10n joint-torque regressor of the rigid body: rnea = regressor @ inertial_parameters()."""
        return pin.computeJointTorqueRegressor(self.model, self.data, self._q(q), self._q(qd, 'qd'),
                                               self._q(qdd, 'qdd')).copy()

    def inertial_parameters(self) -> np.ndarray:
        """Per link (m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) about the joint frame, stacked (10n)."""
        return np.concatenate([self.model.inertias[j].toDynamicParameters() for j in range(1, self.n + 1)])

    def urdf(self) -> str:
        """The URDF this model was loaded from."""
        return self._urdf


def _attribute_arrays(root: ElementTree.Element, names: tuple[str, ...], model: pin.Model) -> Drives:
    n = len(names)
    drive = {key: np.zeros(n) for key in ('rotor_inertia', 'stribeck_static', 'offset')}
    drive['gear_ratio'], drive['stribeck_velocity'] = np.ones(n), np.full(n, 0.01)
    for element in root.iter('irb_drive'):
        name = element.get('joint')
        if name not in names:
            raise InputError(f'irb_drive for unknown joint {name!r}')
        for key in drive:
            if element.get(key) is not None:
                drive[key][names.index(name)] = float(element.get(key))
    coupling = np.eye(n)
    element = root.find('irb_coupling')
    if element is not None:
        order = element.get('joints', '').split()
        matrix = np.array([[float(v) for v in row.split()] for row in element.get('matrix', '').split(';')])
        if tuple(order) != names or matrix.shape != (n, n):
            raise InputError('irb_coupling must list every joint in the model order with an n x n matrix')
        coupling = matrix
    values = [drive[k] for k in ('gear_ratio', 'rotor_inertia')]
    return Drives(*values, np.array(model.friction), np.array(model.damping), drive['stribeck_static'],
                  drive['stribeck_velocity'], coupling, drive['offset'])


def load_urdf(text: str, name: str = '', gravity: Sequence[float] = STANDARD_GRAVITY_VECTOR) -> ArmModel:
    """The ArmModel of a URDF (text): Pinocchio's rigid body, the drive data of `<irb_drive>`/`<irb_coupling>`
    (else gear 1, no rotor), Coulomb and viscous friction from `<dynamics friction damping>`. InputError in one
    line when the URDF is unphysical (irb_model.validation: its XML numbers, then Pinocchio's bodies)."""
    from irb_model.validation import body_problems, one_line, urdf_problems

    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise InputError(f'{name or "URDF"}: cannot be loaded ({str(error).splitlines()[0]})') from None
    label = name or root.get('name', 'URDF')
    problems = urdf_problems(root)  # before Pinocchio: urdfdom loads an unreadable inertial as no mass
    if problems:
        raise InputError(f'{label}: {one_line(problems)}')
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as error:
        raise InputError(f'{label}: cannot be loaded ({str(error).splitlines()[0]})') from None
    if any(model.joints[j].nq != 1 for j in range(1, model.njoints)):
        raise InputError(f'{label}: only 1-DOF joints (revolute, prismatic) are supported')
    model.gravity = pin.Motion(np.array(gravity, dtype=float), np.zeros(3))
    names = tuple(model.names[1:])
    drives = _attribute_arrays(root, names, model)
    arm = ArmModel(model, drives, text, name or root.get('name', ''))
    problems = body_problems(arm)
    if problems:
        raise InputError(f'{label}: {one_line(problems)}')
    return arm
