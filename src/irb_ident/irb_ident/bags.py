"""Run bags: rosbag2 directories (metadata.yaml version 9, MCAP storage) written and read without ROS.

No rclpy here: rosbags writes and reads, mcap streams damaged files for recovery. Every failure to read or
write a bag is a `BagError` with a one-line message.

Crash safety. rosbags' MCAP writer keeps the open chunk in memory until it exceeds 1 MiB (hard-coded in
`McapWriter.write`) and writes metadata.yaml and the MCAP summary only at close(). At 1 kHz /joint_states (six
joints: 291 bytes per MCAP record) plus commands (59 bytes) a chunk holds 3.0 s (2.2 s with the 127-byte
reference as well), all lost by kill -9; a run shorter than that leaves nothing. `BagWriter` therefore closes
the open chunk and flushes the file to the operating system every `flush_period` of wall time (default
0.25 s; checked on every write, and by `flush_if_due()`, which recorder_node also calls every 0.05 s so a
stream that stops is flushed too). After kill -9 the file holds every message the writer had been given up to
the last flush: at most `flush_period` (+ 0.05 s once the stream has stopped) is lost. Measured with
recorder_node recording sim_node + pd_node in real time at 1 kHz, kill -9 after 1.5 s, then `recover_bag`,
10 runs: 0.005-0.245 s of /joint_states lost against what another process had received at the kill (0-237
messages against the recorder's own count); with rosbags' chunking alone (flush_period 10 s), 0.5-1.1 s in
5 runs, up to 3.0 s. Flushing costs one chunk per period (400 chunks per 100 s; reading them is as fast). The
file is not fsync'ed: the bound holds for a crashed process, not a crashed operating system. `recover_bag`
rebuilds a readable bag from the complete chunks (test/test_bags.py checks all this).

Speed. Messages of one shape (same joint names and array lengths, frame id) differ only in the bytes of their
stamp and float64 values, so batches are packed and unpacked with numpy through a byte template
(`_CdrLayout`) instead of one rosbags (de)serialization per message. On the 2-core machine: 100k JointState
messages are read in 0.42-0.51 s (AnyReader's raw messages, 0.2 s of it; with per-message deserialization
1.5 s); 100 s of a 1 kHz run is written in 0.9-1.0 s (200k messages), 1.3 s with the reference (300k).
"""

from __future__ import annotations

import math
import shutil
import struct
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection as RosbagsConnection
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from irb_model import JOINT_NAMES

JOINT_STATES = '/joint_states'
COMMANDS = '/effort_controller/commands'
REFERENCE = '/excitation/reference'
TOPICS: dict[str, str] = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
}
BAG_VERSION = 9
DEFAULT_FLUSH_PERIOD = 0.25  # s of wall time between chunk flushes: the data lost at most by kill -9
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_NS = 1_000_000_000
# What rosbags and the YAML parser raise on unreadable input (plus the OS and struct errors of truncated data).
_READ_ERRORS = (AnyReaderError, ReaderError, SerdeError, yaml.YAMLError, OSError, struct.error, ValueError,
                KeyError, TypeError, EOFError)


class BagError(Exception):
    """A bag cannot be read or written; str() is one line for the user."""


# -- CDR of the three message types ---------------------------------------------------------------------------
def _f64(values: Any) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1)


def _header(stamp_ns: int, frame_id: str = '') -> Any:
    sec, nanosec = divmod(int(stamp_ns), _NS)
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


# -- byte templates: batches of one message shape -------------------------------------------------------------
_STAMP_SENTINEL = (1_522_771_350, 987_654_321)  # (sec, nanosec) with bytes no other field of ours contains


def _float_sentinel(index: int) -> bytes:
    return bytes([0xA7, index & 0xFF, index >> 8, 0xE3, 0x91, 0x2B, 0xD4, 0x41])  # a finite double


def _find_once(template: bytes, pattern: bytes) -> int:
    if template.count(pattern) != 1:
        raise RuntimeError(f'sentinel {pattern.hex()} not unique in a CDR template')
    return template.index(pattern)


class _CdrLayout:
    """Where the header stamp and each float64 value sit in the CDR bytes of one message shape.

    `build(stamp_ns, values)` makes a message of the shape; it is called once with sentinel values to find the
    byte offsets. All other bytes (encapsulation, names, lengths, padding) are the same in every message of the
    shape, which `unpack` checks.
    """

    def __init__(self, build: Callable[[int, np.ndarray], bytes], n_values: int, stamped: bool) -> None:
        sentinels = [_float_sentinel(k) for k in range(n_values)]
        values = np.frombuffer(b''.join(sentinels), '<f8')
        sec, nanosec = _STAMP_SENTINEL
        template = build(sec * _NS + nanosec if stamped else 0, values)
        columns = [_find_once(template, s) + np.arange(8) for s in sentinels]
        self.value_columns = np.concatenate(columns) if columns else np.zeros(0, int)
        self.stamp_columns = (np.concatenate([_find_once(template, struct.pack('<i', sec)) + np.arange(4),
                                              _find_once(template, struct.pack('<I', nanosec)) + np.arange(4)])
                              if stamped else None)
        self.size = len(template)
        self.n_values = n_values
        self.template = np.frombuffer(template, np.uint8)
        fixed = np.ones(self.size, bool)
        fixed[self.value_columns] = False
        if self.stamp_columns is not None:
            fixed[self.stamp_columns] = False
        self.fixed_columns = np.flatnonzero(fixed)

    def pack(self, values: np.ndarray, stamps_ns: np.ndarray | None = None) -> list[bytes]:
        """One message per row of `values` (n x n_values), stamped with `stamps_ns` (n)."""
        n = len(values)
        rows = np.tile(self.template, (n, 1))
        rows[:, self.value_columns] = np.ascontiguousarray(values, '<f8').view(np.uint8).reshape(n, -1)
        if self.stamp_columns is not None:
            sec, nanosec = np.divmod(np.asarray(stamps_ns, np.int64), _NS)
            stamp = np.column_stack([sec.astype('<i4'), nanosec.astype('<u4').view('<i4')])
            rows[:, self.stamp_columns] = stamp.view(np.uint8).reshape(n, 8)
        data = rows.tobytes()
        return [data[k * self.size:(k + 1) * self.size] for k in range(n)]

    def unpack(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For rows of CDR bytes (n x size): which have this shape, their stamps [ns] and values (n x n_values)."""
        n = len(rows)
        matches = (rows[:, self.fixed_columns] == self.template[self.fixed_columns]).all(axis=1)
        values = np.ascontiguousarray(rows[:, self.value_columns]).view('<f8').reshape(n, self.n_values)
        stamps = np.zeros(n, np.int64)
        if self.stamp_columns is not None:
            stamp = np.ascontiguousarray(rows[:, self.stamp_columns]).view('<i4').reshape(n, 2)
            stamps = stamp[:, 0].astype(np.int64) * _NS + stamp[:, 1].view('<u4')
        return matches, stamps, values


@lru_cache(maxsize=16)
def _joint_state_layout(names: tuple[str, ...], sizes: tuple[int, int, int], frame_id: str = '') -> _CdrLayout:
    """JointState with `names` and (position, velocity, effort) lengths `sizes`; values in that order."""
    n_position, n_velocity, _ = sizes

    def build(stamp_ns: int, v: np.ndarray) -> bytes:
        split = n_position + n_velocity
        return joint_state_cdr(stamp_ns, names, v[:n_position], v[n_position:split], v[split:], frame_id)

    return _CdrLayout(build, sum(sizes), stamped=True)


@lru_cache(maxsize=16)
def _float64_array_layout(n: int) -> _CdrLayout:
    return _CdrLayout(lambda _stamp, v: float64_array_cdr(v), n, stamped=False)


@lru_cache(maxsize=16)
def _joint_trajectory_layout(joint_names: tuple[str, ...]) -> _CdrLayout:
    """One point: positions, velocities, accelerations of each joint, in that order."""
    n = len(joint_names)
    return _CdrLayout(lambda stamp, v: joint_trajectory_cdr(stamp, joint_names, v[:n], v[n:2 * n], v[2 * n:]),
                      3 * n, stamped=True)


# -- writing ----------------------------------------------------------------------------------------------------
class BagWriter:
    """A new rosbag2 bag directory (metadata.yaml version 9, one MCAP file); a context manager.

    With `flush_period` (s) the open chunk is closed and the file flushed to the OS at least that often while
    messages are written (and whenever `flush()` is called), so kill -9 loses at most that much; None keeps
    rosbags' 1 MiB chunks (offline writing). Leaving the context closes the bag (MCAP summary, metadata.yaml),
    also when the body raised, so what was written stays readable.
    """

    def __init__(self, path: str | Path, flush_period: float | None = DEFAULT_FLUSH_PERIOD) -> None:
        self.path = Path(path)
        self.flush_period = flush_period
        self.counts: dict[str, int] = {}
        self._connections: dict[str, RosbagsConnection] = {}
        self._writer: Writer | None = None
        self._next_flush = math.inf

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    @property
    def mcap_path(self) -> Path:
        return self.path / f'{self.path.name}.mcap'

    def open(self) -> BagWriter:
        if self.path.exists():
            raise BagError(f'{self.path} exists already; a bag is never overwritten')
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        try:
            writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f'{self.path}: cannot create the bag: {error}') from None
        storage = writer.storage
        if not all(hasattr(storage, name) for name in ('chunk', 'close_chunk', 'bio')):
            writer.abort()
            raise BagError('this rosbags version has no McapWriter.close_chunk: crash-safe flushing needs '
                           'rosbags 0.11 (see constraints.txt)')
        storage.bio.flush()  # the MCAP header is on disk from the start
        self._writer = writer
        self._schedule_flush()
        return self

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Any] = ()) -> None:
        """Declare `topic` with a ROS 2 type name (e.g. 'sensor_msgs/msg/JointState') before writing to it."""
        writer = self._open_writer()
        if topic in self._connections:
            raise BagError(f'{self.path}: topic {topic} added twice')
        if msgtype not in TYPESTORE.types:
            raise BagError(f'{self.path}: unknown message type {msgtype!r} for {topic} (not a ROS 2 Jazzy type)')
        self._connections[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                                         offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one CDR message with log time `log_time_ns` (ns, >= 0)."""
        writer = self._open_writer()
        try:
            writer.write(self._connections[topic], log_time_ns, data)
        except KeyError:
            raise BagError(f'{self.path}: topic {topic} was not added') from None
        except (OSError, OverflowError) as error:
            raise BagError(f'{self.path}: cannot write: {error}') from None
        self.counts[topic] += 1
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """flush() when `flush_period` has passed since the last one."""
        if time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and hand the file's buffer to the OS."""
        storage = self._open_writer().storage
        try:
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        except OSError as error:
            raise BagError(f'{self.path}: cannot write: {error}') from None
        self._schedule_flush()

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; a closed writer ignores further close() calls."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
        except (WriterError, OSError) as error:
            writer.abort()
            raise BagError(f'{self.path}: cannot close the bag: {error}') from None

    def _open_writer(self) -> Writer:
        if self._writer is None:
            raise BagError(f'{self.path}: the bag is not open')
        return self._writer

    def _schedule_flush(self) -> None:
        self._next_flush = math.inf if self.flush_period is None else time.monotonic() + self.flush_period

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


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
    if not np.all(np.isfinite(t)) or t.min() < 0.0:
        raise BagError('t must be finite and >= 0 s (it becomes the stamps and log times)')
    stamps = np.round(t * _NS).astype(np.int64)
    index = JOINT_NAMES.index(joint)
    n, n_joints = len(t), len(JOINT_NAMES)
    position = np.tile(np.insert(np.asarray(hold_positions, float), index, 0.0), (n, 1))
    velocity, effort = np.zeros((n, n_joints)), np.zeros((n, n_joints))
    position[:, index], velocity[:, index], effort[:, index] = q, qd, u
    streams = {
        JOINT_STATES: _joint_state_layout(JOINT_NAMES, (n_joints,) * 3).pack(
            np.hstack([position, velocity, effort]), stamps),
        COMMANDS: _float64_array_layout(1).pack(u[:, None]),
    }
    if reference is not None:
        q_d, qd_d, qdd_d = _columns(*reference, names='reference (q_d, qd_d, qdd_d)')
        if len(q_d) != n:
            raise BagError(f'the reference has {len(q_d)} samples, the run {n}')
        streams[REFERENCE] = _joint_trajectory_layout((joint,)).pack(np.column_stack([q_d, qd_d, qdd_d]), stamps)
    with BagWriter(path, flush_period=None) as writer:
        for topic in streams:
            writer.add_topic(topic, TOPICS[topic])
        messages = list(streams.items())
        for k, stamp in enumerate(stamps.tolist()):
            for topic, data in messages:
                writer.write(topic, stamp, data[k])
    return writer.path


# -- reading ----------------------------------------------------------------------------------------------------
def _bag_directory(path: str | Path) -> Path:
    """`path` as a bag directory with metadata.yaml, else BagError saying what is wrong."""
    directory = Path(path)
    if not directory.exists():
        raise BagError(f'{directory}: no such bag directory')
    if not directory.is_dir():
        raise BagError(f'{directory}: not a directory (a rosbag2 bag is a directory with metadata.yaml)')
    if not (directory / 'metadata.yaml').is_file():
        if any(directory.glob('*.mcap')):
            raise BagError(f'{directory}: no metadata.yaml, an interrupted recording? '
                           f'`irb-bag recover {directory}` rebuilds it')
        raise BagError(f'{directory}: no metadata.yaml, not a rosbag2 bag')
    return directory


def latest_bag(root: str | Path) -> Path:
    """The bag directory under `root` completed last (by its metadata.yaml); a recording still open (no
    metadata.yaml yet) does not count."""
    directory = Path(root)
    completed = [meta for meta in directory.glob('*/metadata.yaml') if meta.is_file()] if directory.is_dir() else []
    if not completed:
        raise BagError(f'{directory}: no complete bag (a directory with metadata.yaml) yet')
    return max(completed, key=lambda meta: (meta.stat().st_mtime_ns, meta.parent.name)).parent


@contextmanager
def _bag_errors(directory: Path) -> Iterator[None]:
    """Turn what rosbags raises on a damaged bag into a BagError."""
    try:
        yield
    except _READ_ERRORS as error:
        detail = ' '.join(str(error).split()) or type(error).__name__
        raise BagError(f'{directory}: unreadable bag ({detail}); if it was cut short, '
                       f'`irb-bag recover {directory}` may rebuild it') from None


def read_topic(path: str | Path, topic: str) -> list[bytes]:
    """The CDR bytes of every message on `topic`, in log-time order."""
    directory = _bag_directory(path)
    with _bag_errors(directory), AnyReader([directory], default_typestore=TYPESTORE) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise BagError(f'{directory}: no topic {topic} in the bag (topics: {topics})')
        return [bytes(raw) for _, _, raw in reader.messages(connections=connections)]


@dataclass(frozen=True, eq=False)
class JointRun:
    """One joint's samples from /joint_states: t [s] (header stamps), q [rad], qd [rad/s], u [N m] (effort,
    the applied torque), the sampling rate [Hz] estimated from the stamps, and where they came from."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    rate: float
    joint: str
    source: Path
    repeated_stamps: int = 0  # messages dropped because they repeated the previous stamp (lockstep hand-shake)

    def __len__(self) -> int:
        return len(self.t)


def _decode_joint(raws: list[bytes], joint: str, source: Path) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and (q, qd, u) columns of `joint` in JointState CDR messages.

    The shape of the first message is decoded in bulk with its byte template; messages of another shape
    (other names or lengths) are deserialized one by one.
    """
    msgtype = TOPICS[JOINT_STATES]
    first = TYPESTORE.deserialize_cdr(raws[0], msgtype)
    names = tuple(first.name)
    if joint not in names:
        raise BagError(f'{source}: joint {joint} is not in {JOINT_STATES} (joints: {", ".join(names) or "none"})')
    sizes = (len(first.position), len(first.velocity), len(first.effort))
    layout = _joint_state_layout(names, sizes, first.header.frame_id)
    index = names.index(joint)
    missing = [field for field, size in zip(('position', 'velocity', 'effort'), sizes, strict=True) if index >= size]
    if missing:
        raise BagError(f'{source}: {JOINT_STATES} has no {" or ".join(missing)} for {joint}')
    wanted = [index, sizes[0] + index, sizes[0] + sizes[1] + index]
    n = len(raws)
    stamps, values = np.zeros(n, np.int64), np.zeros((n, 3))
    same_size = np.fromiter(map(len, raws), np.int64, n) == layout.size
    fast = np.flatnonzero(same_size)
    joined = b''.join(raws) if len(fast) == n else b''.join(raws[k] for k in fast)
    rows = np.frombuffer(joined, np.uint8).reshape(len(fast), layout.size)
    matches, fast_stamps, fast_values = layout.unpack(rows)
    stamps[fast[matches]], values[fast[matches]] = fast_stamps[matches], fast_values[matches][:, wanted]
    done = np.zeros(n, bool)
    done[fast[matches]] = True
    for k in np.flatnonzero(~done):
        msg = TYPESTORE.deserialize_cdr(raws[k], msgtype)
        try:
            i = list(msg.name).index(joint)
            values[k] = msg.position[i], msg.velocity[i], msg.effort[i]
        except (ValueError, IndexError):
            raise BagError(f'{source}: {JOINT_STATES} message {k} has no position, velocity and effort for '
                           f'{joint}') from None
        stamps[k] = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
    return stamps, values


def read_joint_run(path: str | Path, joint: str = 'joint_6') -> JointRun:
    """Read `joint`'s samples from a bag's /joint_states.

    A message that repeats the previous stamp (sim_node's lockstep hand-shake re-publishes t = 0) is dropped;
    stamps that go backwards (two runs in one bag) are an error.
    """
    directory = _bag_directory(path)
    raws = read_topic(directory, JOINT_STATES)
    if len(raws) < 2:
        raise BagError(f'{directory}: {len(raws)} messages on {JOINT_STATES}, a run needs at least 2')
    with _bag_errors(directory):
        stamps, values = _decode_joint(raws, joint, directory)
    keep = np.concatenate([[True], np.diff(stamps) != 0])
    stamps, values = stamps[keep], values[keep]
    steps = np.diff(stamps)
    if np.any(steps < 0):
        k = int(np.flatnonzero(steps < 0)[0]) + 1
        raise BagError(f'{directory}: {JOINT_STATES} stamps go backwards at sample {k} '
                       f'({stamps[k - 1] / _NS:.6f} s -> {stamps[k] / _NS:.6f} s); more than one run in the bag?')
    if len(stamps) < 2:
        raise BagError(f'{directory}: every {JOINT_STATES} message has the same stamp')
    arrays = [stamps / _NS, *values.T.copy()]
    for array in arrays:
        array.setflags(write=False)
    t, q, qd, u = arrays
    return JointRun(t, q, qd, u, rate=float(_NS / np.median(steps[steps > 0])), joint=joint, source=directory,
                    repeated_stamps=int(np.count_nonzero(~keep)))


def bag_info(path: str | Path) -> dict[str, Any]:
    """What is in a bag: path, storage, version, files, size [bytes], message count, start, end [ns since the
    clock's epoch], duration [s], and per topic its type and count. A bag without messages is a BagError."""
    directory = _bag_directory(path)
    with _bag_errors(directory):
        metadata = yaml.safe_load((directory / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        with Reader(directory) as reader:
            topics = {name: {'type': info.msgtype, 'count': info.msgcount} for name, info in reader.topics.items()}
            count, start, end = reader.message_count, reader.start_time, reader.end_time
    if count == 0:
        raise BagError(f'{directory}: the bag holds no messages')
    files = [str(f) for f in metadata.get('relative_file_paths', [])]
    return {'path': str(directory), 'storage': metadata.get('storage_identifier', ''),
            'version': metadata.get('version'), 'files': files,
            'size_bytes': sum((directory / Path(f).name).stat().st_size for f in files),
            'message_count': count, 'start_ns': start, 'end_ns': end, 'duration': (end - start) / _NS,
            'topics': topics}


def _wall_date(stamp_ns: int) -> str:
    """', from YYYY-MM-DD HH:MM:SS UTC' for a wall-clock log time (after 2001), '' for simulated time."""
    if stamp_ns < 10**9 * _NS:
        return ''
    return ', from ' + datetime.fromtimestamp(stamp_ns / _NS, tz=UTC).strftime('%Y-%m-%d %H:%M:%S UTC')


def format_bag_info(info: dict[str, Any]) -> str:
    """bag_info as readable text: a summary, then one line per topic with its type, count and rate."""
    duration = info['duration']
    lines = [f'bag:       {info["path"]}',
             f'storage:   {info["storage"]} (rosbag2 version {info["version"]}), {len(info["files"])} file(s), '
             f'{info["size_bytes"] / 1e6:.1f} MB',
             f'duration:  {duration:.3f} s (log time {info["start_ns"] / _NS:.6f} .. {info["end_ns"] / _NS:.6f} s'
             f'{_wall_date(info["start_ns"])})',
             f'messages:  {info["message_count"]}', 'topics:']
    width = max(len(name) for name in info['topics'])
    type_width = max(len(topic['type']) for topic in info['topics'].values())
    for name, topic in info['topics'].items():
        rate = f'{(topic["count"] - 1) / duration:8.1f} Hz' if duration > 0 and topic['count'] > 1 else ''
        lines.append(f'  {name:<{width}}  {topic["type"]:<{type_width}}  {topic["count"]:>9} msgs  {rate}'.rstrip())
    return '\n'.join(lines) + '\n'


# -- recovery ---------------------------------------------------------------------------------------------------
class _WholeRecords:
    """A binary file for mcap's stream reader where a read that the file cannot fill ends the stream.

    mcap's StreamReader already stops (EndOfFile) at a record cut short by the end of the file, but with
    record_size_limit=None a damaged length field makes it read(length) first, and a file object allocates
    that length up front (MemoryError for a garbage 2^45). Here such a read ends the stream instead.
    """

    def __init__(self, stream: IO[bytes], size: int) -> None:
        self._stream = stream
        self._size = size

    def read(self, length: int = -1) -> bytes:
        if length is not None and length > self._size - self._stream.tell():
            raise EndOfFile()
        return self._stream.read(length)


def _copy_complete_records(source: Path, writer: BagWriter) -> None:
    """Copy every topic and every message of `source` (.mcap) that lies in a complete record into `writer`.

    This is mcap's NonSeekingReader without its message filter: its StreamReader (record_size_limit=None)
    streams the records in file order, so the channels come too and a topic without messages is kept.
    """
    schemas: dict[int, str] = {}
    topics: dict[int, str] = {}
    with source.open('rb') as stream:
        records = StreamReader(_WholeRecords(stream, source.stat().st_size), record_size_limit=None).records
        try:
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel) and record.id not in topics:
                    if record.schema_id not in schemas:
                        raise BagError(f'{source}: topic {record.topic} has no schema (message type)')
                    topics[record.id] = record.topic
                    if record.topic not in writer.counts:
                        qos = record.metadata.get('offered_qos_profiles', '')
                        writer.add_topic(record.topic, schemas[record.schema_id], parse_qos(qos) if qos else ())
                elif isinstance(record, Message) and record.channel_id in topics:
                    writer.write(topics[record.channel_id], record.log_time, record.data)
        except (EndOfFile, McapError, struct.error, ValueError):
            pass  # the end of what was written before the crash, or the first damaged record


def recover_bag(path: str | Path, out: str | Path | None = None) -> Path:
    """Rebuild a readable bag (MCAP with summary, metadata.yaml) from the .mcap data in bag directory `path`.

    Every message in a complete MCAP record is kept, including from a file cut short by a crash; the rest
    (at most the last chunk) is lost. The result goes to `out` (default: DIR-recovered next to DIR); the
    original is only read.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise BagError(f'{directory}: no such bag directory')
    files = sorted(directory.glob('*.mcap'))
    if not files:
        raise BagError(f'{directory}: no .mcap file to recover')
    target = Path(out) if out is not None else directory.with_name(directory.name + '-recovered')
    if target.exists():
        raise BagError(f'{target} exists already; choose another output directory')
    writer = BagWriter(target, flush_period=None).open()
    try:
        for file in files:
            _copy_complete_records(file, writer)
        if not sum(writer.counts.values()):
            raise BagError(f'{directory}: no complete MCAP chunk on disk, nothing to recover (the recording '
                           'ended before its first flush, or the data is not MCAP)')
        writer.close()
    except BagError:
        with suppress(BagError):
            writer.close()
        shutil.rmtree(target)  # only what this call created
        raise
    return target
