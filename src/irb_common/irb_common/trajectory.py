"""trajectory_msgs/JointTrajectory: building references from samples, and reading one as it is followed."""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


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


class ReceivedTrajectory:
    """A JointTrajectory as a controller or driver follows it: point times [ns] and (q, q', q'') per point of the
    named joints (floats for one joint, arrays (3, n) for n: sample() is the same arithmetic on both). Point i
    applies from header.stamp + time_from_start_i (stamp 0: `now_ns`, the latest state's time) until the next,
    extended from the point with its velocity and acceleration (pbrc_node's and egm_driver_node's reading)."""

    def __init__(self, times_ns: list[int], points: list) -> None:
        self.times_ns, self.points = times_ns, points

    @classmethod
    def of(cls, msg: JointTrajectory, joints: Sequence[str], now_ns: int) -> ReceivedTrajectory:
        """The trajectory of `joints` in `msg` (ValueError with the reason when it cannot be followed)."""
        names = list(msg.joint_names)
        missing = [j for j in joints if j not in names]
        if missing:
            raise ValueError(f'reference without {", ".join(missing)}')
        columns, n = [names.index(j) for j in joints], len(names)
        start = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec or now_ns
        times, points = [], []
        for point in msg.points:
            if len(point.positions) != n or len(point.velocities) not in (0, n) or len(point.accelerations) not in (
                    0, n):
                raise ValueError('reference point with wrong sizes')
            values = np.zeros((3, len(columns)))
            values[0] = [point.positions[c] for c in columns]
            if point.velocities:
                values[1] = [point.velocities[c] for c in columns]
            if point.accelerations:
                values[2] = [point.accelerations[c] for c in columns]
            if not np.all(np.isfinite(values)):
                raise ValueError('reference point with NaN/inf')
            times.append(start + point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec)
            points.append(values)
        if not points or any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError('empty reference or points out of time order')
        if len(joints) == 1:  # floats: the one-joint controller's fast path
            points = [(float(v[0, 0]), float(v[1, 0]), float(v[2, 0])) for v in points]
        return cls(times, points)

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
