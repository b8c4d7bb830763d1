"""trajectory_msgs/JointTrajectory: building references from samples, and reading one as it is followed."""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.hardware import JointLimits
from irb_model.errors import InputError


def trajectory_message(joints: str | Sequence[str], stamp: TimeMsg, times: np.ndarray, q: np.ndarray,
                       qd: np.ndarray, qdd: np.ndarray) -> JointTrajectory:
    """One point per sample: time_from_start = times [s] after `stamp`, positions/velocities/accelerations of
    `joints` (one name: q, qd, qdd of shape (N,); n names: (N, n))."""
    names = [joints] if isinstance(joints, str) else list(joints)
    trajectory = JointTrajectory(joint_names=names)
    trajectory.header.stamp = stamp
    shape = (len(np.asarray(times)), len(names))
    rows = [np.asarray(x, dtype=float).reshape(shape).tolist() for x in (q, qd, qdd)]
    for t, a, b, c in zip(np.asarray(times).tolist(), *rows, strict=True):
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        trajectory.points.append(JointTrajectoryPoint(positions=a, velocities=b, accelerations=c,
                                                      time_from_start=DurationMsg(sec=sec, nanosec=nanosec)))
    return trajectory


@dataclass(frozen=True)
class TrajectoryChecks:
    """What a trajectory for a robot must satisfy before it is followed (an EGM driver's): every point within the
    working range and speed limits, the speed implied between consecutive points (|q_i+1 - q_i| / (t_i+1 - t_i))
    within the limits too, each point's own motion (extended with its velocity and acceleration, as it is followed)
    within the range until the next point and meeting it within velocity x jump_time (else the reference would
    jump there), a start at most `horizon` [s] ahead, at most `max_points` points."""

    limits: JointLimits
    horizon: float
    max_points: int
    jump_time: float = 0.016  # s: a point's own motion may miss the next point by what the limit covers in this


class ReceivedTrajectory:
    """A JointTrajectory as a controller or driver follows it: point times [ns] and (q, q', q'') per point of the
    named joints (floats for one joint, arrays (3, n) for n: sample() is the same arithmetic on both). Point i
    applies from header.stamp + time_from_start_i (stamp 0: `now_ns`, the latest state's time) until the next,
    extended from the point with its velocity and acceleration (pbrc_node's and egm_driver_node's reading)."""

    def __init__(self, times_ns: list[int], points: list) -> None:
        self.times_ns, self.points = times_ns, points

    @classmethod
    def of(cls, msg: JointTrajectory, joints: Sequence[str], now_ns: int, checks: TrajectoryChecks | None = None,
           start: np.ndarray | None = None) -> ReceivedTrajectory:
        """The trajectory of `joints` in `msg` (InputError with the reason when it cannot be followed). With
        `checks`, the rules of TrajectoryChecks; with `start` (where the robot's reference is now) a first point
        still in the future is reached from `start` at constant speed (the segment checked like the others),
        instead of a jump to it when its time comes."""
        names = list(msg.joint_names)
        missing = [j for j in joints if j not in names]
        if missing:
            raise InputError(f'reference without {", ".join(missing)}')
        points = msg.points
        if checks is not None and len(points) > checks.max_points:
            raise InputError(f'{len(points)} points, more than max_trajectory_points {checks.max_points}')
        if not points:
            raise InputError('empty reference or points out of time order')
        columns, n = [names.index(j) for j in joints], len(names)
        values = np.zeros((len(points), 3, len(columns)))
        for field, index in (('positions', 0), ('velocities', 1), ('accelerations', 2)):
            rows = [getattr(point, field) for point in points]
            sizes = {len(row) for row in rows}
            if sizes - ({n} if index == 0 else {0, n}):
                raise InputError('reference point with wrong sizes')
            if n in sizes:
                values[:, index] = np.array([row if len(row) else np.zeros(n) for row in rows], dtype=float)[
                    :, columns]
        if not np.all(np.isfinite(values)):
            raise InputError('reference point with NaN/inf')
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec or now_ns
        times = np.array([p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec for p in points],
                         dtype=np.int64) + stamp
        if np.any(np.diff(times) < 0):
            raise InputError('empty reference or points out of time order')
        first = 0
        if start is not None and times[0] > now_ns:  # reach the first point from where the robot is, in its time
            segment = np.zeros((1, 3, len(columns)))
            segment[0, 0] = start
            segment[0, 1] = (values[0, 0] - start) / ((times[0] - now_ns) * 1e-9)
            values, times, first = np.concatenate([segment, values]), np.concatenate([[now_ns], times]), 1
        if checks is not None:
            _check(values, times, now_ns, joints, checks, first)
        times_ns = times.tolist()
        if len(joints) == 1:  # floats: the one-joint controller's fast path
            return cls(times_ns, [tuple(v) for v in values[:, :, 0].tolist()])
        return cls(times_ns, list(values))

    @property
    def end_ns(self) -> int:
        return self.times_ns[-1]

    def sample(self, t_ns: int) -> tuple:
        """(q, q', q'') at t [ns], extended from the last point before t with its q' and q''."""
        i = max(0, bisect.bisect_right(self.times_ns, t_ns) - 1)
        q, qd, qdd = self.points[i]
        dt = max(0.0, (t_ns - self.times_ns[i]) * 1e-9)
        rate = qd + qdd * dt
        return q + (qd + rate) * (0.5 * dt), rate, qdd  # q + qd dt + qdd dt^2 / 2


def _check(values: np.ndarray, times: np.ndarray, now_ns: int, joints: Sequence[str], checks: TrajectoryChecks,
           first: int) -> None:
    """TrajectoryChecks' rules on point values (N, 3, n) at `times` [ns]; `first` points were prepended (the
    segment from the robot's reference). InputError naming the joint, the point and the value."""
    ahead = (times[first] - now_ns) * 1e-9
    if ahead > checks.horizon:
        raise InputError(f'starts {ahead:.3g} s from now, beyond trajectory_horizon {checks.horizon:g} s')
    limits = checks.limits
    q, qd = values[:, 0], values[:, 1]
    outside = (q < limits.lower) | (q > limits.upper)
    if np.any(outside):
        i, k = np.argwhere(outside)[0]
        raise InputError(f'point {i - first}: {joints[k]} at {q[i, k]:.4g} rad outside the working range '
                         f'[{limits.lower[k]:.4g}, {limits.upper[k]:.4g}]')
    fast = np.abs(qd[first:]) > limits.velocity  # the prepended segment's speed is its implied speed, below
    if np.any(fast):
        i, k = np.argwhere(fast)[0]
        raise InputError(f'point {i}: {joints[k]} speed {qd[first + i, k]:.4g} rad/s above its limit '
                         f'{limits.velocity[k]:.4g}')
    step = np.abs(np.diff(q, axis=0))
    duration = np.diff(times)[:, None] * 1e-9
    with np.errstate(divide='ignore', invalid='ignore'):
        implied = np.where(step > 0, step / duration, 0.0)
    fast = implied > limits.velocity * (1 + 1e-9)
    if np.any(fast):
        i, k = np.argwhere(fast)[0]
        where = 'the robot\'s reference and point 0' if i < first else f'points {i - first} and {i + 1 - first}'
        raise InputError(f'{joints[k]} would move {implied[i, k]:.4g} rad/s between {where} '
                         f'({step[i, k]:.4g} rad in {duration[i, 0] * 1e3:.4g} ms; limit {limits.velocity[k]:.4g} '
                         'rad/s)')
    # each point as it is followed: q + qd t + qdd t^2 / 2 for t in [0, duration], from the first given point on
    qdd, span = values[:, 2], duration[:, 0][:, None]
    reached = q[:-1] + qd[:-1] * span + 0.5 * qdd[:-1] * span * span
    missed = np.abs(reached - q[1:])
    jumps = missed > limits.velocity * checks.jump_time
    jumps[:first] = False
    if np.any(jumps):
        i, k = np.argwhere(jumps)[0]
        raise InputError(f'point {i - first}: {joints[k]} extended with its velocity and acceleration reaches '
                         f'{reached[i, k]:.4g} rad at point {i + 1 - first}, which is at {q[i + 1, k]:.4g} rad (a jump '
                         f'of {missed[i, k]:.4g} rad)')
    with np.errstate(divide='ignore', invalid='ignore'):
        turn = np.where(qdd[:-1] != 0, -qd[:-1] / qdd[:-1], 0.0)
    turn = np.where((turn > 0) & (turn < span), turn, 0.0)
    extreme = q[:-1] + qd[:-1] * turn + 0.5 * qdd[:-1] * turn * turn
    outside = (np.minimum(extreme, reached) < limits.lower - 1e-12) | (np.maximum(extreme, reached) > limits.upper
                                                                          + 1e-12)
    if np.any(outside):
        i, k = np.argwhere(outside)[0]
        raise InputError(f'point {i - first}: {joints[k]} extended with its velocity and acceleration leaves the '
                         f'working range [{limits.lower[k]:.4g}, {limits.upper[k]:.4g}] before point {i + 1 - first}')

