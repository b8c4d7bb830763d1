"""The motion limiter for n joints (ROS-free): minimum-jerk moves through six-joint waypoints,
slowed down until every joint's speed, acceleration and the arm's inverse-dynamics torque (with load data) fit."""

from __future__ import annotations

import numpy as np
import pytest

from irb_model.arm import LoadData
from irb_model.limits import MotionLimitSet, time_scaling
from irb_model.robots import load_robot
from irb_model.trajectories import PointToPoint, TimeScaled

WAYPOINTS = ((0.0, 0.0, 0.0, 0.0, 0.5, 0.0), (1.0, 0.4, -0.3, 1.0, 0.2, 1.5), (-0.5, 0.2, 0.1, -0.5, 0.8, -1.0))


def test_six_joint_point_to_point_is_minimum_jerk_per_joint() -> None:
    """All joints leave and reach each waypoint together, at rest; peak speed 1.875 |dq| / move_time per joint."""
    path = PointToPoint(WAYPOINTS, move_time=2.0, dwell=0.5)
    q, qd, qdd = path.sample(np.array([0.0, 0.5, 2.5, 5.0]))
    assert q.shape == (4, 6)
    assert np.allclose(q[1], WAYPOINTS[0]) and np.allclose(q[2], WAYPOINTS[1]) and np.allclose(q[3], WAYPOINTS[2])
    assert np.allclose(qd[[1, 2, 3]], 0.0) and np.allclose(qdd[[1, 2, 3]], 0.0)
    _, middle_speed, _ = path(0.5 + 1.0)  # the middle of the first move
    assert np.allclose(middle_speed, 1.875 * (np.array(WAYPOINTS[1]) - WAYPOINTS[0]) / 2.0)
    with pytest.raises(ValueError, match='waypoints'):
        PointToPoint(((0.0, 1.0), (1.0,)), 1.0)


def _check(scaled, arm, limits, times) -> None:
    """The scaled path within every limit (the bisection leaves at most 1e-9 of it)."""
    q, qd, qdd = scaled.sample(times)
    assert np.all(np.max(np.abs(qd), axis=0) <= np.asarray(limits.velocity) * (1 + 1e-9))
    assert np.all(np.max(np.abs(qdd), axis=0) <= np.asarray(limits.acceleration) * (1 + 1e-9))
    loaded = arm.with_payload(limits.payload)
    torque = np.array([loaded.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
    assert np.all(np.max(np.abs(torque), axis=0) <= limits.utilisation * np.asarray(limits.effort_limit) * (1 + 1e-9))


def test_the_limiter_slows_the_arm_to_its_binding_joint() -> None:
    """A fast cycle (0.3 s moves): the speed of a joint binds first and is named; the slowed path keeps every
    limit of every joint. With the rated 6 kg payload and 80 % of the effort limits the torque binds instead."""
    arm = load_robot('irb140')
    path = PointToPoint(WAYPOINTS, move_time=0.3)
    times = np.linspace(0.0, 3 * 0.3, 901)
    limits = MotionLimitSet(velocity=arm.limits['velocity'], acceleration=np.full(6, 30.0),
                            effort_limit=arm.limits['effort'], model=arm)
    scaling = time_scaling(path.sample, times, limits)
    assert scaling.factor > 1.0 and 'of joint_' in scaling.binding
    _check(TimeScaled(path, scaling.factor), arm, limits, times * scaling.factor)
    heavy = MotionLimitSet(effort_limit=0.8 * arm.limits['effort'], model=arm, payload=LoadData(6.0, (0.1, 0, -0.05)))
    slow = time_scaling(path.sample, times, heavy)
    assert slow.binding.startswith('effort limit of joint_')
    _check(TimeScaled(path, slow.factor), arm, heavy, times * slow.factor)


def test_a_path_gravity_alone_overloads_is_refused() -> None:
    arm = load_robot('irb140')
    stretched = PointToPoint(((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1.5, 0.0, 0.0, 0.0, 0.0)), move_time=5.0)
    limits = MotionLimitSet(effort_limit=np.full(6, 5.0), model=arm)
    with pytest.raises(ValueError, match='gravity alone .* at joint_2'):
        time_scaling(stretched.sample, np.linspace(0.0, 5.0, 101), limits)
