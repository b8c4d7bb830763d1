"""Payload identification (ROS-free): the mass, centre of mass and inertia of a part the arm carries, from a
motion with it and the arm's identified model (what ABB's LoadIdentify does).

The part's ten inertial parameters phi (mass m, first moments m c, inertia about the last joint's origin) add to
the last link's, and the joint torques are linear in them (Pinocchio's joint-torque regressor):

    tau - ID_arm(q, q', q'') = Y_n(q, q', q'') phi

with Y_n the last link's ten columns of the standard regressor (irb_model.regressor) and ID_arm the identified arm
without the part. The record is processed as for the arm (irb_ident.arm.processing: its uniform segments, the
zero-phase low-pass of q at the cut-off rule, band-limited derivatives, the same low-pass on both sides of the
equation, decimation, the filters' edges and the rows of resting drives out); phi by ordinary least squares with
covariance sigma^2 (Y^T Y)^-1, sigma^2 from the residual. The part is then given in the frame it is carried at
(the flange): m, com = (m c) / m and the inertia about the com, each with its standard deviation (first-order
propagation through the frame change, which is a fixed rotation and offset). A mass not above 5 of its
standard deviations is refused: no part, or a model that is not the arm without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from irb_ident.arm.processing import ArmSignals, ProcessingOptions, SignalError, decimation, derivatives, refresh_stale
from irb_ident.signals import CUTOFF_FACTOR, lowpass, motion_cutoff
from irb_model.arm import ArmModel, LoadData
from irb_model.regressor import StandardModel
from irb_model.zero_phase import EDGE_CYCLES

MIN_SIGNIFICANCE = 5.0  # a mass below this many of its standard deviations is no part (refused)
MAX_MASS_REL_STD = 0.02  # an estimate is accepted (pushed to a controller) when its mass's standard deviation is at
MAX_COM_STD = 0.005  # most this share of it and its centre of mass's at most this [m] on every axis: the accuracy
# a controller's load data needs (ABB's LoadIdentify reports its own; the 2 % and 5 mm)


@dataclass(frozen=True)
class PayloadEstimate:
    """The identified part in `frame`: mass [kg], com [m], inertia about the com (ixx iyy izz ixy ixz iyz) [kg m^2]
    and their standard deviations; rows of the fit and the residual's RMS [N m]."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]
    mass_std: float
    com_std: tuple[float, float, float]
    frame: str
    rows: int
    residual_rms: float

    def load_data(self) -> LoadData:
        """As the load data pbrc_node and sim_node take (payload.mass, payload.com, payload.inertia)."""
        return LoadData(self.mass, self.com, self.inertia, self.frame)

    def as_json(self) -> dict:
        return {'frame': self.frame, 'mass': self.mass, 'mass_std': self.mass_std, 'com': list(self.com),
                'com_std': list(self.com_std), 'inertia': list(self.inertia), 'rows': self.rows,
                'residual_rms': self.residual_rms}

    def parameters(self) -> dict:
        """pbrc_node's load-data parameters (a params file's ros__parameters, or `ros2 param set` one by one)."""
        return {'payload.mass': self.mass, 'payload.com': list(self.com), 'payload.inertia': list(self.inertia)}

    def problems(self, max_mass_rel_std: float = MAX_MASS_REL_STD, max_com_std: float = MAX_COM_STD) -> list[str]:
        """Why the estimate is not precise enough to load into a controller (empty: accepted)."""
        found = []
        if self.mass_std > max_mass_rel_std * self.mass:
            found.append(f'mass +- {self.mass_std:.2g} kg is more than {100 * max_mass_rel_std:g} % of '
                         f'{self.mass:.3g} kg')
        if max(self.com_std) > max_com_std:
            found.append(f'centre of mass +- {1e3 * max(self.com_std):.2g} mm on an axis, more than '
                         f'{1e3 * max_com_std:g} mm')
        return found

    def summary(self) -> str:
        com = ', '.join(f'{1e3 * c:.1f} +- {1e3 * s:.1f}' for c, s in zip(self.com, self.com_std, strict=True))
        return (f'payload at {self.frame}: mass {self.mass:.4g} +- {self.mass_std:.2g} kg, centre of mass [{com}] mm, '
                f'inertia about it {", ".join(f"{x:.3g}" for x in self.inertia)} kg m^2 ({self.rows} rows, residual '
                f'{self.residual_rms:.3g} N m)')


def _rows(arm: ArmModel, signals: ArmSignals, options: ProcessingOptions) -> tuple[np.ndarray, np.ndarray]:
    """(Y, y) of one uniform segment: the last link's columns and the torque the arm without the part leaves."""
    standard = StandardModel(arm)
    rate, n = signals.rate, arm.n
    positions = refresh_stale(signals.q)[0]
    cutoff = options.cutoff_hz or motion_cutoff(positions, 1.0 / rate, CUTOFF_FACTOR, window=True)
    q, qd, qdd = derivatives(positions, rate, cutoff, options.order)
    w = standard.regressor(q, qd, qdd).reshape(len(q), n, -1)
    predicted = w @ standard.values()
    link = w[:, :, 10 * (n - 1):10 * n]
    factor = decimation(rate, cutoff, options.rate_hz)
    parallel = min(options.parallel_ratio * cutoff, 0.4 * rate / factor)
    link = lowpass(link.reshape(len(q), -1), parallel, rate, options.order).reshape(link.shape)
    left = lowpass(signals.tau - predicted, parallel, rate, options.order)
    edge = int(math.ceil(EDGE_CYCLES * rate * (1.0 / cutoff + 1.0 / parallel)))
    keep = np.arange(edge, len(q) - edge, factor)
    moving = np.abs(qd[keep]) >= options.rest_speed  # (rows, n): a resting drive's friction is not the part's
    alive = np.ones(n, bool)
    alive[list(signals.dead)] = False
    chosen = moving & alive[None, :]
    return link[keep][chosen], left[keep][chosen]


def identify_payload(arm: ArmModel, signals: ArmSignals, frame: str = 'flange',
                     options: ProcessingOptions | None = None) -> PayloadEstimate:
    """The part carried at `frame` during the motion of `signals`, `arm` being the arm without it."""
    options = options or ProcessingOptions()
    if tuple(arm.joint_names) != signals.joint_names:
        raise SignalError(f'the record has joints {", ".join(signals.joint_names)}, the model '
                          f'{", ".join(arm.joint_names)}')
    parts = []
    for _, piece in signals.pieces():
        try:
            parts.append(_rows(arm, piece, options))
        except (ValueError, np.linalg.LinAlgError):
            continue  # a segment too short for the filters
    if not parts:
        raise SignalError('the record is too short for the filters: no rows to identify the payload from')
    y_matrix = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    if len(y) < 20 or np.linalg.matrix_rank(y_matrix) < 10:
        raise SignalError(f'the motion does not determine the payload ({len(y)} rows of rank '
                          f'{np.linalg.matrix_rank(y_matrix) if len(y) else 0}, 10 needed): move the wrist joints '
                          '(a designed excitation of joints 4-6, or any motion turning the part about three axes)')
    phi, *_ = np.linalg.lstsq(y_matrix, y, rcond=None)
    residual = y - y_matrix @ phi
    sigma2 = float(residual @ residual) / max(len(y) - 10, 1)
    covariance = sigma2 * np.linalg.inv(y_matrix.T @ y_matrix)
    mass, mass_std = float(phi[0]), math.sqrt(covariance[0, 0])
    if not mass > MIN_SIGNIFICANCE * mass_std:
        raise SignalError(f'the identified payload mass is {mass:.3g} +- {mass_std:.2g} kg, not above '
                          f'{MIN_SIGNIFICANCE:g} standard deviations: no part carried, or the arm model is not the '
                          'arm without it')
    carried = arm.model.frames[arm.model.getFrameId(frame)] if arm.model.existFrame(frame) else None
    if carried is None:
        raise SignalError(f'{arm.name}: no frame {frame!r}')
    in_joint = pin.Inertia.FromDynamicParameters(phi)
    in_frame = carried.placement.actInv(in_joint)
    rotation = carried.placement.rotation
    # com in the joint's axes c = (m c) / m: its Jacobian in phi[0:4], then the fixed rotation into the frame's axes
    c = phi[1:4] / mass
    jacobian = np.hstack([-c[:, None] / mass, np.eye(3) / mass])
    com_covariance = rotation.T @ jacobian @ covariance[:4, :4] @ jacobian.T @ rotation
    rotational = in_frame.inertia
    return PayloadEstimate(mass, tuple(float(x) for x in in_frame.lever),
                           tuple(float(x) for x in (rotational[0, 0], rotational[1, 1], rotational[2, 2],
                                                    rotational[0, 1], rotational[0, 2], rotational[1, 2])),
                           mass_std, tuple(float(x) for x in np.sqrt(np.diag(com_covariance))),
                           frame, len(y), float(np.sqrt(np.mean(residual**2))))
