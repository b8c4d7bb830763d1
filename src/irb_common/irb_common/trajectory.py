"""Building trajectory_msgs/JointTrajectory references (one joint) from sampled q_d, q_d', q_d''."""

from __future__ import annotations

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
