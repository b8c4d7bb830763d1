"""The suite's three topics, their ROS 2 Jazzy types (one rosbags typestore) and their CDR bytes, without ROS.

/joint_states (sensor_msgs/JointState), /effort_controller/commands (std_msgs/Float64MultiArray) and
/excitation/reference (trajectory_msgs/JointTrajectory) as CDR bytes (what a raw subscription receives and a bag
holds), built with the typestore one message at a time (batches of one shape: irb_bags.layout). Header stamps
are builtin_interfaces/Time (int32 sec, uint32 nanosec): a stamp in [0, MAX_STAMP_NS] ns fits, every one
exactly (`stamps_of`, `check_stamps`); `header_stamp_ns` reads it back from the bytes of any stamped message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from irb_bags.errors import BagError

JOINT_STATES = '/joint_states'
COMMANDS = '/effort_controller/commands'
REFERENCE = '/excitation/reference'
TOPICS: dict[str, str] = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NS = 1_000_000_000
# Header stamps are builtin_interfaces/Time: int32 sec, uint32 nanosec. A stamp in [0, MAX_STAMP_NS] fits (every
# one exactly); a later one would wrap to a negative sec (read back as a new run).
MAX_STAMP_NS = (2**31 - 1) * NS + NS - 1
DECODE_ERRORS = (SerdeError, KeyError, ValueError, IndexError, struct.error)  # deserialize_cdr on bad bytes
_STAMP_FORMATS = ('>iI', '<iI')  # by the low bit of the CDR encapsulation's second byte: big, little endian


def stamps_of(t: np.ndarray) -> np.ndarray:
    """Header stamps [ns] (int64) of times t [s]: BagError unless every t is finite and a stamp fits the header
    (0 <= t < 2^31 s: builtin_interfaces/Time's int32 sec, MAX_STAMP_NS). Checked before the conversion, so
    no value wraps or overflows."""
    t = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(t)) or t.min() < 0.0:
        raise BagError('t must be finite and >= 0 s (it becomes the stamps and log times)')
    stamps = np.round(t * NS)
    if stamps.max() > MAX_STAMP_NS:
        k = int(np.argmax(stamps > MAX_STAMP_NS))
        raise BagError(f't[{k}] = {float(t[k])!r} s does not fit a header stamp (builtin_interfaces/Time: int32 sec, '
                       f'at most {MAX_STAMP_NS / NS:.9f} s)')
    return stamps.astype(np.int64)


def check_stamps(stamps_ns: np.ndarray) -> np.ndarray:
    """`stamps_ns` (int64 ns) if each fits a header stamp (0 .. MAX_STAMP_NS), else BagError naming the first."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    bad = np.flatnonzero((stamps < 0) | (stamps > MAX_STAMP_NS))
    if len(bad):
        raise BagError(f'stamp {int(stamps[bad[0]])} ns (sample {int(bad[0])}) does not fit a header stamp '
                       f'(builtin_interfaces/Time: int32 sec, 0 .. {MAX_STAMP_NS} ns)')
    return stamps


def _f64(values: Any) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).reshape(-1)  # rosbags serializes contiguous arrays only


def _header(stamp_ns: int, frame_id: str = '') -> Any:
    sec, nanosec = divmod(int(check_stamps(np.array([stamp_ns]))[0]), NS)
    types = TYPESTORE.types
    return types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                                        frame_id=frame_id)


def joint_state_cdr(stamp_ns: int, names: Sequence[str], position: Any, velocity: Any, effort: Any,
                    frame_id: str = '') -> bytes:
    """A sensor_msgs/JointState as CDR bytes (what a raw subscription receives)."""
    msg = TYPESTORE.types[TOPICS[JOINT_STATES]](header=_header(stamp_ns, frame_id), name=list(names),
                                          position=_f64(position), velocity=_f64(velocity), effort=_f64(effort))
    return bytes(TYPESTORE.serialize_cdr(msg, TOPICS[JOINT_STATES]))


def float64_array_cdr(data: Any) -> bytes:
    """A std_msgs/Float64MultiArray with an empty layout (what an effort controller takes) as CDR bytes."""
    types = TYPESTORE.types
    msg = types[TOPICS[COMMANDS]](layout=types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                                  data=_f64(data))
    return bytes(TYPESTORE.serialize_cdr(msg, TOPICS[COMMANDS]))


def joint_trajectory_cdr(stamp_ns: int, joint_names: Sequence[str], positions: Any, velocities: Any,
                         accelerations: Any) -> bytes:
    """A trajectory_msgs/JointTrajectory with one point (time_from_start 0) as CDR bytes."""
    types = TYPESTORE.types
    point = types['trajectory_msgs/msg/JointTrajectoryPoint'](
        positions=_f64(positions), velocities=_f64(velocities), accelerations=_f64(accelerations),
        effort=_f64([]), time_from_start=types['builtin_interfaces/msg/Duration'](sec=0, nanosec=0))
    msg = types[TOPICS[REFERENCE]](header=_header(stamp_ns), joint_names=list(joint_names), points=[point])
    return bytes(TYPESTORE.serialize_cdr(msg, TOPICS[REFERENCE]))


def is_stamped(msgtype: str) -> bool:
    """Whether messages of ROS 2 type `msgtype` begin with a std_msgs/Header (JointState, JointTrajectory)."""
    fields = TYPESTORE.fielddefs[msgtype][1] if msgtype in TYPESTORE.fielddefs else []
    return bool(fields) and fields[0][0] == 'header' and fields[0][1][1] == 'std_msgs/msg/Header'


def header_stamp_ns(data: bytes) -> int:
    """The header stamp [ns] in the CDR bytes of a stamped message: after the 4-byte encapsulation header,
    int32 sec and uint32 nanosec. struct.error or IndexError if `data` is too short."""
    sec, nanosec = struct.unpack_from(_STAMP_FORMATS[data[1] & 1], data, 4)
    return sec * NS + nanosec
