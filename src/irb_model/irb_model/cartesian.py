"""Tool motions of an arm: inverse kinematics and motion plans of joint moves and straight Cartesian lines.

Inverse kinematics by damped least squares (Levenberg-Marquardt on Pinocchio's SE(3) log error, expressed in
the tool frame): dq = J^T (J J^T + mu^2 I)^-1 e, e = log6(T(q)^-1 T_target), iterated to |e| <= tolerance.
Warm-started from the previous sample of a path, it converges in one or two steps. It returns the solution
nearest the start, never a different branch of the arm (a jump of the wrist would be refused by the limiter).

A plan is a start pose and segments, each timed by the minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 +
6 tau^5 (zero velocity and acceleration at both ends, so the segments join with continuous acceleration):

- `JointMove(target, duration)`: every joint from where it is to `target` [rad];
- `LinearMove(displacement, duration)`: the tool's origin along a straight line by `displacement` [m] in
  base_link axes, its orientation held: IK on a `step` grid;
- `Dwell(duration)`.

The whole plan is sampled on one grid of `step` s and interpolated by a C2 cubic spline with zero end velocity
(trajectories.SampledReference), so it is a Reference like any other: the limiter can slow it down and the
nodes can publish it. Interpolating a min-jerk move of amplitude A and duration T on a step h errs by about
(h/T)^4 A in position (1e-11 rad for h = 2 ms, T = 1 s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.trajectories import SampledReference


class InverseKinematicsError(InputError):
    """No joint solution reaches the pose within the tolerance (out of reach, singular, or out of range)."""


def inverse_kinematics(arm: ArmModel, target: np.ndarray, start: Sequence[float], frame: str = 'tool0',
                       tolerance: float = 1e-10, iterations: int = 100, damping: float = 1e-6) -> np.ndarray:
    """q with the pose of `frame` = `target` (4x4 in base_link) nearest `start` [rad] (module docstring)."""
    model, data = arm.model, arm.data
    frame_id = model.getFrameId(frame)
    goal = pin.SE3(np.asarray(target, dtype=float))
    q = np.array(start, dtype=float)
    error = np.full(6, math.inf)
    for _ in range(iterations):
        pin.framesForwardKinematics(model, data, q)
        offset = data.oMf[frame_id].actInv(goal)
        error = pin.log6(offset).vector
        if np.linalg.norm(error) <= tolerance:
            break
        # d error / dq = -Jlog6(offset^-1) J_local (Pinocchio's inverse-kinematics example)
        jacobian = -pin.Jlog6(offset.inverse()) @ pin.computeFrameJacobian(model, data, q, frame_id,
                                                                            pin.ReferenceFrame.LOCAL)
        q = q - jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping**2 * np.eye(6), error)
    else:
        raise InverseKinematicsError(f'{arm.name}: inverse kinematics did not converge (|error| '
                                     f'{np.linalg.norm(error):.2e} after {iterations} steps): out of reach or singular')
    low, high = arm.limits['lower'], arm.limits['upper']
    outside = [name for name, a, lo, hi in zip(arm.joint_names, q, low, high, strict=True) if not lo <= a <= hi]
    if outside:
        raise InverseKinematicsError(f'{arm.name}: the pose needs {", ".join(outside)} outside the working range')
    return q


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1] (Flash and Hogan 1985), clipped outside."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


@dataclass(frozen=True)
class JointMove:
    target: tuple[float, ...]  # rad
    duration: float  # s
    label: str = 'move'


@dataclass(frozen=True)
class LinearMove:
    displacement: tuple[float, float, float]  # m, base_link axes
    duration: float  # s
    label: str = 'line'


@dataclass(frozen=True)
class Dwell:
    duration: float  # s
    label: str = 'dwell'


Segment = JointMove | LinearMove | Dwell


@dataclass(frozen=True)
class PlannedSegment:
    """Where a segment lies in the plan's time [s], and its kind ('joint', 'line', 'dwell')."""

    label: str
    kind: str
    start: float
    end: float


@dataclass(frozen=True)
class MotionPlan:
    """The sampled plan: `reference` (q_d, q_d', q_d'' at any t; the last pose held after `duration`), the
    segments' times and the grid it was built from (times (N,), q (N, n))."""

    reference: SampledReference
    segments: tuple[PlannedSegment, ...]
    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def segment(self, label: str) -> PlannedSegment:
        for segment in self.segments:
            if segment.label == label:
                return segment
        raise KeyError(f'no segment {label!r} in the plan ({", ".join(s.label for s in self.segments)})')


def plan_motion(arm: ArmModel, start: Sequence[float], segments: Sequence[Segment], step: float = 0.002,
                frame: str = 'tool0') -> MotionPlan:
    """Sample `segments` from the joint pose `start` [rad] on a `step` grid (module docstring)."""
    if not (math.isfinite(step) and 0.0 < step <= 0.05):
        raise InputError(f'step must be in (0, 0.05] s, got {step!r}')
    q = np.array(start, dtype=float)
    if q.shape != (arm.n,):
        raise InputError(f'start must have {arm.n} joint positions, got {q.shape}')
    rows, planned, t = [q.copy()], [], 0.0
    for segment in segments:
        if not (math.isfinite(segment.duration) and segment.duration > 0.0):
            raise InputError(f'{segment.label}: duration must be finite and > 0 s, got {segment.duration!r}')
        count = max(2, round(segment.duration / step))
        tau = np.arange(1, count + 1) / count
        if isinstance(segment, JointMove):
            target = np.asarray(segment.target, dtype=float)
            if target.shape != (arm.n,) or not np.all(np.isfinite(target)):
                raise InputError(f'{segment.label}: target must be {arm.n} finite joint positions')
            block = q + np.outer(minimum_jerk(tau), target - q)
            kind = 'joint'
        elif isinstance(segment, LinearMove):
            displacement = np.asarray(segment.displacement, dtype=float)
            if displacement.shape != (3,) or not np.all(np.isfinite(displacement)):
                raise InputError(f'{segment.label}: displacement must be 3 finite values [m]')
            pose = arm.forward_kinematics(q, frame)
            block, guess = np.empty((count, arm.n)), q
            for i, s in enumerate(minimum_jerk(tau)):
                target = pose.copy()
                target[:3, 3] += s * displacement
                block[i] = guess = inverse_kinematics(arm, target, guess, frame)
            kind = 'line'
        else:
            block = np.repeat(q[None, :], count, axis=0)
            kind = 'dwell'
        rows.append(block)
        planned.append(PlannedSegment(segment.label, kind, t, t + count * step))
        t += count * step
        q = block[-1].copy()
    positions = np.vstack([rows[0][None, :], *rows[1:]])
    times = np.arange(len(positions)) * step
    return MotionPlan(SampledReference(times, positions), tuple(planned), times, positions)
