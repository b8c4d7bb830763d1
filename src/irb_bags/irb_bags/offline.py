"""Offline runs as bags: arrays of samples written as a live recording would be (ROS-free), whole or not at all.

`write_run_bag` writes one joint's run as sim_node + a controller publish it (/joint_states of six joints,
/effort_controller/commands, optionally /excitation/reference): irb-excite's output. `write_arm_bag` writes n
joints' samples as /joint_states alone: irb-bag import and merge-torque. Every message of sample k is stamped
and logged at t[k]; the messages are packed through byte templates (irb_bags.layout) and written by a
`BagWriter` without time-based flushes inside `whole_bag`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from irb_bags.cdr import COMMANDS, JOINT_STATES, REFERENCE, TOPICS, check_stamps, stamps_of
from irb_bags.errors import BagError
from irb_bags.layout import float64_array_layout, joint_state_layout, joint_trajectory_layout
from irb_bags.writer import BagWriter, whole_bag
from irb_model import JOINT_NAMES


def _columns(*arrays: Any, names: str) -> list[np.ndarray]:
    """1-D float arrays of one length, else BagError naming them."""
    columns = [np.asarray(a, dtype=np.float64) for a in arrays]
    if any(c.ndim != 1 for c in columns) or len({len(c) for c in columns}) != 1:
        shapes = ', '.join(str(c.shape) for c in columns)
        raise BagError(f'{names} must be 1-D arrays of one length, got shapes {shapes}')
    return columns


def write_run_bag(path: str | Path, t: Any, q: Any, qd: Any, u: Any,
                  reference: tuple[Any, Any, Any] | None = None, joint: str = 'joint_6',
                  hold_positions: Sequence[float] = (0.0,) * 5) -> Path:
    """Write an offline run as a live recording of sim_node + a controller looks; return the bag directory.

    /joint_states carries joint_1..joint_6, `joint` with q [rad], qd [rad/s], u [N m] as position, velocity,
    effort, the others at `hold_positions` at rest; /effort_controller/commands carries [u]; with `reference`
    = (q_d, qd_d, qdd_d), /excitation/reference carries a one-point JointTrajectory for `joint`. Every message
    of sample k is stamped and logged at t[k] [s].
    """
    t, q, qd, u = _columns(t, q, qd, u, names='t, q, qd, u')
    if not len(t):
        raise BagError('a run needs at least one sample')
    if joint not in JOINT_NAMES:
        raise BagError(f'joint {joint!r} is not one of {", ".join(JOINT_NAMES)}')
    if len(hold_positions) != len(JOINT_NAMES) - 1:
        raise BagError(f'hold_positions needs {len(JOINT_NAMES) - 1} values, got {len(hold_positions)}')
    stamps = stamps_of(t)
    index = JOINT_NAMES.index(joint)
    n, n_joints = len(t), len(JOINT_NAMES)
    position = np.tile(np.insert(np.asarray(hold_positions, float), index, 0.0), (n, 1))
    velocity, effort = np.zeros((n, n_joints)), np.zeros((n, n_joints))
    position[:, index], velocity[:, index], effort[:, index] = q, qd, u
    streams = {
        JOINT_STATES: joint_state_layout(JOINT_NAMES, (n_joints,) * 3).pack(
            np.hstack([position, velocity, effort]), stamps),
        COMMANDS: float64_array_layout(1).pack(u[:, None]),
    }
    if reference is not None:
        q_d, qd_d, qdd_d = _columns(*reference, names='reference (q_d, qd_d, qdd_d)')
        if len(q_d) != n:
            raise BagError(f'the reference has {len(q_d)} samples, the run {n}')
        streams[REFERENCE] = joint_trajectory_layout((joint,)).pack(np.column_stack([q_d, qd_d, qdd_d]), stamps)
    return _write_streams(path, streams, stamps)


def _write_streams(path: str | Path, streams: dict[str, list[bytes]], stamps: np.ndarray) -> Path:
    """A new bag with one message of each stream per stamp [ns] (stamp = log time), in stamp order; whole or
    not at all (whole_bag)."""
    with whole_bag(path) as temporary, BagWriter(temporary, flush_period=None) as writer:
        for topic in streams:
            writer.add_topic(topic, TOPICS[topic])
        messages = list(streams.items())
        for k, stamp in enumerate(stamps.tolist()):
            for topic, data in messages:
                writer.write(topic, stamp, data[k])
    return Path(path)


def _samples(name: str, values: Any, shape: tuple[int, int]) -> np.ndarray:
    """`values` as a finite float array of `shape` (samples x joints), else BagError naming the first bad one."""
    array = np.asarray(values, dtype=np.float64)
    if array.shape != shape:
        raise BagError(f'{name} must have shape {shape} (samples x joints), got {array.shape}')
    bad = np.argwhere(~np.isfinite(array))
    if len(bad):
        raise BagError(f'{name}[{bad[0][0]}, {bad[0][1]}] is {array[tuple(bad[0])]}: every value must be finite')
    return array


def write_arm_bag(path: str | Path, t: Any, q: Any, qd: Any | None, effort: Any,
                  joint_names: Sequence[str], stamps_ns: Any | None = None) -> Path:
    """Write n joints' samples as a bag with /joint_states alone; return the bag directory.

    t [s] (N, finite, >= 0, strictly increasing at 1 ns: it becomes each message's header stamp and log time),
    q [rad], qd [rad/s] and effort [N m] (N x n, finite), `joint_names` (n, distinct) the JointState names.
    qd None writes an empty velocity field (JointState's "not measured"; not zeros, which would read as a
    measured rest): read_arm_run(..., require_velocity=False) then gives qd None. read_arm_run reads back q, qd
    and effort bit for bit and t as stamps / 1e9 (t rounded to whole ns). `stamps_ns` (N, int) gives the stamps
    exactly instead (t's float64 holds 0.24 us steps near 2^31 s): irb-bag import parses them from the text.
    The bag is written whole or not at all (whole_bag); t beyond 2^31 s is refused (stamps_of).
    """
    names = tuple(str(name) for name in joint_names)
    if not names or len(set(names)) != len(names):
        raise BagError(f'joint_names must be distinct and at least one, got {", ".join(names) or "none"}')
    (t,) = _columns(t, names='t')
    if len(t) < 2:
        raise BagError(f'a run needs at least 2 samples, got {len(t)}')
    if stamps_ns is None:
        stamps = stamps_of(t)
    else:
        stamps = check_stamps(stamps_ns)
        if stamps.shape != t.shape:
            raise BagError(f'stamps_ns must have the shape of t {t.shape}, got {stamps.shape}')
    back = np.flatnonzero(np.diff(stamps) <= 0)
    if len(back):
        k = int(back[0])
        raise BagError(f't must increase (by 1 ns at least): t[{k + 1}] = {float(t[k + 1])!r} s follows '
                       f't[{k}] = {float(t[k])!r} s')
    shape = (len(t), len(names))
    columns = [_samples('q', q, shape), *([] if qd is None else [_samples('qd', qd, shape)]),
               _samples('effort', effort, shape)]
    layout = joint_state_layout(names, (len(names), 0 if qd is None else len(names), len(names)))
    return _write_streams(path, {JOINT_STATES: layout.pack(np.hstack(columns), stamps)}, stamps)
