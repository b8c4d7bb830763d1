"""One regressor for the whole arm: tau = W(q, qd, qdd) theta, its base parameters, and physical realisability.

The standard parameters theta (the thesis's eq. 3.11 generalised to n joints, thesis eq. 2.64 plus the drives):
- per link (the body each joint moves), Pinocchio's 10 inertial parameters about the joint frame:
  m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz (named `link_3.m`, `link_3.mx`, ..., `link_3.Izz`);
- per drive, in joint-equivalent units (irb_model.arm.Drives: motor i turns at w_i = (C qd)_i, C the coupling):
  rotor inertia `joint_i.Ia` [kg m^2] (A = C^T diag(Ia) C, Ia = gear^2 J_m), viscous `joint_i.fv` [N m s/rad],
  Coulomb `joint_i.fc` [N m], a constant `joint_i.offset` [N m], and with `stribeck` the breakaway excess
  `joint_i.fs` [N m] with the description's fixed Stribeck speed vs_i (column sign(w) exp(-(w/vs)^2)).
A motor's columns reach every joint it drives through C^T, so a coupled wrist needs no extra columns
(`coupling='tied'`). Real couplings (a bevel-gear wrist) can load the joint they couple into differently from the
motor's own axis: `coupling='free'` gives each off-diagonal path (motor i into joint j != i) its own rotor
inertia, viscous and Coulomb parameters `joint_j.Ia_from_joint_i`, ... (FIGAROH's TX40 example does the same with
its three wrist columns); tied values satisfy them, so the tied model is a special case.

Base parameters (Gautier 1990; Khalil and Dombre): QR with column pivoting of W stacked over random states; the
first r pivots are independent, the others combine into them, theta_b = theta_1 + beta theta_2 with
W_2 = W_1 beta. `BaseParameters.expressions()` says each combination in words.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
import scipy.linalg

from irb_model.arm import ArmModel
from irb_model.errors import InputError

LINK_PARAMETERS = ('m', 'mx', 'my', 'mz', 'Ixx', 'Ixy', 'Iyy', 'Ixz', 'Iyz', 'Izz')
DRIVE_PARAMETERS = ('Ia', 'fv', 'fc', 'offset')
STRIBECK_PARAMETER = 'fs'


@dataclass(frozen=True)
class StandardModel:
    """The standard parameter layout of `arm` and its regressor (one model: the arm; one workspace: its data)."""

    arm: ArmModel
    stribeck: bool = False
    coupling: str = 'tied'
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.coupling not in ('tied', 'free'):
            raise InputError(f"coupling must be 'tied' or 'free', got {self.coupling!r}")
        links = [f'{link}.{p}' for link in self.arm.link_names for p in LINK_PARAMETERS]
        drives = [f'{joint}.{p}' for joint in self.arm.joint_names for p in self.drive_parameters]
        joints = self.arm.joint_names
        paths = [f'{joints[j]}.{t}_from_{joints[i]}' for i, j in self.coupling_paths for t in self.path_parameters]
        object.__setattr__(self, 'names', tuple(links + drives + paths))

    @property
    def coupling_paths(self) -> list[tuple[int, int]]:
        """(motor i, joint j != i) with C[i, j] != 0 that get their own parameters (coupling 'free')."""
        if self.coupling != 'free':
            return []
        matrix = self.arm.drives.coupling
        return [(i, j) for i in range(self.n) for j in range(self.n) if i != j and matrix[i, j] != 0.0]

    @property
    def path_parameters(self) -> tuple[str, ...]:
        return ('Ia', 'fv', 'fc') + ((STRIBECK_PARAMETER,) if self.stribeck else ())

    @property
    def drive_parameters(self) -> tuple[str, ...]:
        return DRIVE_PARAMETERS + ((STRIBECK_PARAMETER,) if self.stribeck else ())

    @property
    def n(self) -> int:
        return self.arm.n

    @property
    def p(self) -> int:
        return len(self.names)

    def _states(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, ...]:
        arrays = tuple(np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
        if any(a.ndim != 2 or a.shape[1] != self.n for a in arrays) or len({a.shape for a in arrays}) != 1:
            shapes = ', '.join(str(np.shape(x)) for x in (q, qd, qdd))
            raise InputError(f'q, qd, qdd must be (N, {self.n}) arrays of one shape, got {shapes}')
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise InputError('q, qd, qdd must be finite')
        return arrays

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """W: (N n) x p for N samples (rows k n .. k n + n - 1 are sample k's joints); one sample gives n x p."""
        q, qd, qdd = self._states(q, qd, qdd)
        samples, n = q.shape
        model, data = self.arm.model, self.arm.data
        rigid = np.empty((samples, n, 10 * n))
        for k in range(samples):
            rigid[k] = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
        return np.concatenate([rigid, self.drive_columns(qd, qdd)], axis=2).reshape(samples * n, self.p)

    def drive_columns(self, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The drive part of W, (N, n, p - 10 n): rotor inertia at qdd, friction and offset at the speed qd."""
        qd, qdd = np.atleast_2d(qd), np.atleast_2d(qdd)
        samples, n = qd.shape
        coupling = self.arm.drives.coupling
        speed, acceleration = qd @ coupling.T, qdd @ coupling.T  # motor side, joint-equivalent units
        bases = [acceleration, speed, np.sign(speed), np.ones_like(speed)]
        if self.stribeck:
            scaled = speed / self.arm.drives.stribeck_velocity
            bases.append(np.sign(speed) * np.exp(-scaled * scaled))
        stacked = np.stack(bases, axis=-1)
        paths = self.coupling_paths
        main = coupling.copy()
        for i, j in paths:  # those paths leave the motor's own columns
            main[i, j] = 0.0
        # drive[k, j, i, t] = basis_t[k, i] C[i, j]: motor i's parameter t seen at joint j
        drive = stacked[:, None, :, :] * main.T[None, :, :, None]
        parts = [drive.reshape(samples, n, -1)]
        kept = [DRIVE_PARAMETERS.index(t) if t in DRIVE_PARAMETERS else len(DRIVE_PARAMETERS)
                for t in self.path_parameters]
        for i, j in paths:  # motor i's Ia, fv, fc (fs) into joint j, own parameters
            block = np.zeros((samples, n, len(kept)))
            block[:, j, :] = coupling[i, j] * stacked[:, i, kept]
            parts.append(block)
        return np.concatenate(parts, axis=2)

    def values(self, arm: ArmModel | None = None) -> np.ndarray:
        """theta of `arm` (default this model's): what its inverse_dynamics computes."""
        arm = arm or self.arm
        drives = arm.drives
        per_drive = [drives.gear_ratio**2 * drives.rotor_inertia, drives.viscous, drives.coulomb, drives.offset]
        if self.stribeck:
            per_drive.append(np.maximum(drives.stribeck_static, drives.coulomb) - drives.coulomb)
        table = np.stack(per_drive, axis=1)
        kept = [self.drive_parameters.index(t) for t in self.path_parameters]
        paths = [table[i, kept] for i, _ in self.coupling_paths]  # tied: a path carries its motor's values
        return np.concatenate([arm.inertial_parameters(), table.ravel(), *paths])

    def link_block(self, theta: np.ndarray, link: int) -> np.ndarray:
        """The 10 inertial parameters of link `link` (0-based) in theta."""
        return np.asarray(theta[10 * link:10 * link + 10], dtype=float)

    def drive_block(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """{'Ia': (n,), 'fv': ..., ...} of theta."""
        k = len(self.drive_parameters)
        block = np.asarray(theta[10 * self.n:10 * self.n + k * self.n], dtype=float).reshape(self.n, k)
        return {name: block[:, t].copy() for t, name in enumerate(self.drive_parameters)}

    def arm_with(self, theta: Sequence[float]) -> ArmModel:
        """The arm with standard parameters theta (link inertias and drives replaced; kinematics and limits kept).

        Raises InputError when a link's parameters are not a rigid body (mass <= 0: Pinocchio needs a centre of
        mass); check `realisable` first."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.p,):
            raise InputError(f'theta must have {self.p} values, got {theta.shape}')
        model = self.arm.model.copy()
        for link in range(self.n):
            block = self.link_block(theta, link)
            if not block[0] > 0.0:
                raise InputError(f'{self.arm.link_names[link]}: mass {block[0]:.4g} kg is not > 0')
            model.inertias[link + 1] = pin.Inertia.FromDynamicParameters(block)
        drive = self.drive_block(theta)
        drives = self.arm.drives
        stribeck = drive['fc'] + drive[STRIBECK_PARAMETER] if self.stribeck else drive['fc'].copy()
        new = replace(drives, rotor_inertia=drive['Ia'] / drives.gear_ratio**2, viscous=drive['fv'],
                      coulomb=drive['fc'], offset=drive['offset'], stribeck_static=stribeck)
        model.armature = np.zeros(self.n)  # ArmModel puts a diagonal armature back into the model
        return ArmModel(model, new, self.arm.urdf(), self.arm.name, self.arm.limits)


def pseudo_inertia(block: Sequence[float]) -> np.ndarray:
    """The 4x4 pseudo-inertia [[Sigma, h], [h^T, m]] of 10 inertial parameters about a frame, with
    Sigma = tr(I)/2 1 - I (I the inertia about the frame origin) and h = m c: positive definite exactly when the
    parameters are those of a rigid body with positive mass (Wensing, Kim and Slotine 2017)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (float(v) for v in block)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    h = np.array([hx, hy, hz])
    return np.block([[sigma, h[:, None]], [h[None, :], np.array([[m]])]])


def realisability(standard: StandardModel, theta: np.ndarray) -> list[str]:
    """What makes theta physically impossible: links whose pseudo-inertia is not positive definite, negative
    rotor inertia or friction. Empty when realisable."""
    problems = []
    for link, name in enumerate(standard.arm.link_names):
        values = np.linalg.eigvalsh(pseudo_inertia(standard.link_block(theta, link)))
        smallest = float(values[0])
        if smallest < -1e-9 * max(float(values[-1]), 0.0) or values[-1] <= 0.0:
            problems.append(f'{name}: pseudo-inertia not positive definite (smallest eigenvalue {smallest:.3g})')
    drive = standard.drive_block(theta)
    for key in ('Ia', 'fv', 'fc'):
        for joint, value in zip(standard.arm.joint_names, drive[key], strict=True):
            if value < 0.0:
                problems.append(f'{joint}.{key} = {value:.4g} < 0')
    return problems


def realisable_block(block: np.ndarray, floor: float) -> np.ndarray:
    """block made realisable: mass at least `floor`, and the second moments of the mass about the centre of mass
    (Sigma_c = tr(I_c)/2 - I_c) at least floor x (1 mm)^2 along every axis."""
    block = np.array(block, dtype=float)
    mass = max(block[0], floor)
    com = block[1:4] / block[0] if block[0] > 0 else np.zeros(3)
    about_com = pin.Inertia.FromDynamicParameters(np.concatenate([[mass], mass * com, block[4:]])).inertia
    about_com = 0.5 * (about_com + about_com.T)
    second = 0.5 * np.trace(about_com) * np.eye(3) - about_com
    values, vectors = np.linalg.eigh(second)
    second = vectors @ np.diag(np.maximum(values, floor * 1e-6)) @ vectors.T
    rotational = np.trace(second) * np.eye(3) - second
    return pin.Inertia(mass, com, rotational).toDynamicParameters()


_INERTIA_MATRIX = [4, 5, 7, 5, 6, 8, 7, 8, 9]  # (Ixx, Ixy, Iyy, Ixz, Iyz, Izz) at 4..9 as a 3 x 3 matrix


def _unrealisable_links(blocks: np.ndarray, floor: float) -> np.ndarray:
    """The links (rows of (n, 10) inertial blocks) to pass through realisable_block: mass below `floor` or a
    second moment about the centre of mass below half of floor x (1 mm)^2 (realisable_block lifts it to the whole:
    a link it has put on that boundary is left alone until it drifts well below, not projected at every step of
    the adaptive law), all links in one batched eigenvalue call (realisable_block costs 0.4 ms a link)."""
    mass, h = blocks[:, 0], blocks[:, 1:4]
    inertia = blocks[:, _INERTIA_MATRIX].reshape(-1, 3, 3)  # about the joint frame
    # second moments about the origin, then about the centre of mass: Sigma_c = Sigma_o - h h^T / m
    second = 0.5 * np.trace(inertia, axis1=1, axis2=2)[:, None, None] * np.eye(3) - inertia
    second -= h[:, :, None] * h[:, None, :] / np.where(mass > 0, mass, 1.0)[:, None, None]
    smallest = np.linalg.eigvalsh(second)[:, 0]
    return np.flatnonzero((mass < floor) | (smallest < 0.5 * floor * 1e-6))


def projected(standard: StandardModel, theta: np.ndarray, mass_floor: float) -> np.ndarray:
    """theta made physically consistent: every link through realisable_block, rotor inertia, viscous and
    Coulomb friction (and Stribeck excess) at least 0; offsets and coupling paths as they are."""
    theta = np.array(theta, dtype=float)
    for link in _unrealisable_links(theta[:10 * standard.n].reshape(standard.n, 10), mass_floor):
        theta[10 * link:10 * link + 10] = realisable_block(standard.link_block(theta, link), mass_floor)
    k = len(standard.drive_parameters)
    drives = theta[10 * standard.n:10 * standard.n + k * standard.n].reshape(standard.n, k)
    positive = [standard.drive_parameters.index(t) for t in ('Ia', 'fv', 'fc', STRIBECK_PARAMETER)
                if t in standard.drive_parameters]
    drives[:, positive] = np.maximum(drives[:, positive], 0.0)
    return theta


def random_states(arm: ArmModel, samples: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q uniform in the working range (+-pi where unlimited), qd within +-the speed limit (3 rad/s where
    none), qdd within +-10 rad/s^2: states that reach every column of the regressor."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(arm.limits['lower']), arm.limits['lower'], -np.pi)
    upper = np.where(np.isfinite(arm.limits['upper']), arm.limits['upper'], np.pi)
    speed = np.where(np.isfinite(arm.limits['velocity']) & (arm.limits['velocity'] > 0), arm.limits['velocity'], 3.0)
    q = rng.uniform(lower, upper, (samples, arm.n))
    return q, rng.uniform(-speed, speed, (samples, arm.n)), rng.uniform(-10.0, 10.0, (samples, arm.n))


@dataclass(frozen=True)
class BaseParameters:
    """theta_b = theta[independent] + beta @ theta[dependent]; W theta = W[:, independent] theta_b."""

    standard: StandardModel
    independent: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray

    @classmethod
    def of(cls, standard: StandardModel, samples: int = 250, seed: int = 0,
           tolerance: float = 1e-8) -> BaseParameters:
        """The base parameters of `standard` from its regressor on `samples` random states.

        Columns are taken in the standard order (link 1 first, the drives last) and one is independent when it
        is not a combination of the independent ones before it (QR of the unit-norm columns, |R_kk| above
        `tolerance`): the earliest link's parameter leads each group, as in Khalil's regrouping, and later links'
        parameters combine into it (e.g. link_1.Izz + joint_1.Ia + ...)."""
        w = standard.regressor(*random_states(standard.arm, samples, seed))
        norms = np.linalg.norm(w, axis=0)
        scale = np.where(norms > 0.0, norms, 1.0)
        r = scipy.linalg.qr(w / scale, mode='r')[0]
        diagonal = np.abs(np.diag(r))
        independent = np.flatnonzero((diagonal > tolerance) & (norms > tolerance * norms.max()))
        dependent = np.setdiff1d(np.arange(standard.p), independent)
        beta = np.linalg.lstsq(w[:, independent], w[:, dependent], rcond=None)[0]
        beta[np.abs(beta) < 1e-9] = 0.0
        return cls(standard, independent, dependent, beta)

    @property
    def count(self) -> int:
        return len(self.independent)

    @property
    def names(self) -> tuple[str, ...]:
        """Each base parameter's leading standard parameter."""
        return tuple(self.standard.names[i] for i in self.independent)

    def columns(self, w: np.ndarray) -> np.ndarray:
        """The base regressor W_b = W[:, independent]."""
        return w[:, self.independent]

    def values(self, theta: np.ndarray) -> np.ndarray:
        """theta_b of standard parameters theta."""
        theta = np.asarray(theta, dtype=float)
        return theta[self.independent] + self.beta @ theta[self.dependent]

    def unidentifiable(self) -> tuple[str, ...]:
        """Standard parameters that move no torque at all (their regressor column is zero)."""
        silent = ~np.any(self.beta != 0.0, axis=0)
        return tuple(self.standard.names[i] for i in self.dependent[silent])

    def expressions(self) -> list[str]:
        """Each base parameter as the standard parameters it combines: 'link_2.Izz + 0.1296 link_3.m + ...'."""
        names = self.standard.names
        lines = []
        for row, index in enumerate(self.independent):
            terms = [names[index]]
            for coefficient, column in sorted(zip(self.beta[row], self.dependent, strict=True),
                                              key=lambda pair: -abs(pair[0])):
                if coefficient != 0.0:
                    sign = '-' if coefficient < 0 else '+'
                    magnitude = abs(coefficient)
                    factor = '' if abs(magnitude - 1.0) < 1e-9 else f'{magnitude:.4g} '
                    terms.append(f'{sign} {factor}{names[column]}')
            lines.append(' '.join(terms))
        return lines
