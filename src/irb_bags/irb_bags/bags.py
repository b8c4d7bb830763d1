"""Run bags: rosbag2 directories (metadata.yaml version 9, MCAP storage) written and read without ROS.

No rclpy here: rosbags writes and reads, mcap decodes independently and its record classes parse damaged files
for recovery. Every failure to read or write a bag is a `BagError` with a one-line message.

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
file is not fsync'ed: the bound holds for a crashed process, not a crashed operating system.

Damage. rosbags writes 0 ("not computed") for every chunk CRC; `BagWriter` writes the CRC-32 of each chunk's
records, so a changed byte in a chunk is detected (rosbags' reader and mcap's check it). `bag_info` checks a
whole bag: every chunk's CRC, every message decoded with the typestore, the index (what rosbags reads) against
the data, metadata.yaml against both. `recover_bag` rebuilds a bag from the intact chunks of a crashed or
damaged file (after a damaged record it searches on for the next chunk whose CRC holds), keeps only messages
that decode, says what it dropped and why, and reads its output back with mcap + mcap_ros2 before it reports
success (test/test_bags.py, test/test_faults_bags.py).

Stamps. Streams whose messages begin with a std_msgs/Header (JointState, JointTrajectory) are periodic: a step
between header stamps longer than GAP_FACTOR (1.5) median steps is a gap (`stamp_gaps`, and `GapTracker` one
stamp at a time in recorder_node), and a stamp that goes backwards begins a new run (a restarted simulator:
`stamp_runs`). Repeated stamps (sim_node's lockstep hand-shake re-publishes t = 0) are neither.

Speed. Messages of one shape (same joint names and array lengths, frame id) differ only in the bytes of their
stamp and float64 values, so batches are packed and unpacked with numpy through a byte template
(`_CdrLayout`) instead of one rosbags (de)serialization per message. On the 2-core machine: 100k JointState
messages are read in 0.42-0.51 s (AnyReader's raw messages, 0.2 s of it; with per-message deserialization
1.5 s); 100 s of a 1 kHz run is written in 0.9-1.0 s (200k messages), 1.3 s with the reference (300k).
A whole arm (`write_arm_bag`, `read_arm_run`: /joint_states of n joints at once; `read_joint_run` is its
one-joint view): 45000 messages of six joints are written in 0.25 s and read in 0.16 s.
"""

from __future__ import annotations

import logging
import math
import mmap
import struct
import time
import zlib
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from datetime import UTC, datetime
from functools import lru_cache
from io import BytesIO
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection as RosbagsConnection
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import write_channel, write_schema
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_typestore
from zstandard import ZstdError

from irb_common.outputs import DIRECTORY, OutputError, whole_output
from irb_model import JOINT_NAMES
from irb_model.errors import InputError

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
# Header stamps are builtin_interfaces/Time: int32 sec, uint32 nanosec. A stamp in [0, MAX_STAMP_NS] fits (every
# one exactly); a later one would wrap to a negative sec (read back as a new run).
MAX_STAMP_NS = (2**31 - 1) * _NS + _NS - 1
# What rosbags, mcap and the YAML parser raise on unreadable input (plus the OS, struct and allocation errors of
# truncated or damaged data; rosbags asserts on some impossible index entries).
_READ_ERRORS = (AnyReaderError, ReaderError, SerdeError, TypesysError, McapError, yaml.YAMLError, OSError,
                struct.error, ValueError, KeyError, TypeError, IndexError, EOFError, OverflowError, MemoryError,
                AssertionError)
_DECODE_ERRORS = (SerdeError, KeyError, ValueError, IndexError, struct.error)  # deserialize_cdr on bad bytes
_LOG = logging.getLogger(__name__)  # read_joint_run's warnings (a bag with several runs, gaps)


class BagError(InputError):
    """A bag cannot be read or written; str() is one line for the user."""


def stamps_of(t: np.ndarray) -> np.ndarray:
    """Header stamps [ns] (int64) of times t [s]: BagError unless every t is finite and a stamp fits the header
    (0 <= t < 2^31 s: builtin_interfaces/Time's int32 sec, MAX_STAMP_NS). Checked before the conversion, so
    no value wraps or overflows."""
    t = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(t)) or t.min() < 0.0:
        raise BagError('t must be finite and >= 0 s (it becomes the stamps and log times)')
    stamps = np.round(t * _NS)
    if stamps.max() > MAX_STAMP_NS:
        k = int(np.argmax(stamps > MAX_STAMP_NS))
        raise BagError(f't[{k}] = {float(t[k])!r} s does not fit a header stamp (builtin_interfaces/Time: int32 sec, '
                       f'at most {MAX_STAMP_NS / _NS:.9f} s)')
    return stamps.astype(np.int64)


def check_stamps(stamps_ns: np.ndarray) -> np.ndarray:
    """`stamps_ns` (int64 ns) if each fits a header stamp (0 .. MAX_STAMP_NS), else BagError naming the first."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    bad = np.flatnonzero((stamps < 0) | (stamps > MAX_STAMP_NS))
    if len(bad):
        raise BagError(f'stamp {int(stamps[bad[0]])} ns (sample {int(bad[0])}) does not fit a header stamp '
                       f'(builtin_interfaces/Time: int32 sec, 0 .. {MAX_STAMP_NS} ns)')
    return stamps


# -- CDR of the three message types ---------------------------------------------------------------------------
def _f64(values: Any) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).reshape(-1)  # rosbags serializes contiguous arrays only


def _header(stamp_ns: int, frame_id: str = '') -> Any:
    sec, nanosec = divmod(int(check_stamps(np.array([stamp_ns]))[0]), _NS)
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


# -- header stamps: gaps and runs of periodic streams ---------------------------------------------------------
GAP_FACTOR = 1.5  # a step between header stamps longer than this many median steps is a gap
MIN_STEPS = 8     # positive steps it takes to know a stream's period (no gap is judged before)
_STAMP_FORMATS = ('>iI', '<iI')  # by the low bit of the CDR encapsulation's second byte: big, little endian


class Gap(NamedTuple):
    """A gap in a stream's header stamps: the stamps [ns] either side of it and the messages missing in it."""

    start_ns: int
    end_ns: int
    missing: int

    @property
    def duration(self) -> float:
        """The step across the gap [s]."""
        return (self.end_ns - self.start_ns) / _NS


def is_stamped(msgtype: str) -> bool:
    """Whether messages of ROS 2 type `msgtype` begin with a std_msgs/Header (JointState, JointTrajectory)."""
    fields = TYPESTORE.fielddefs[msgtype][1] if msgtype in TYPESTORE.fielddefs else []
    return bool(fields) and fields[0][0] == 'header' and fields[0][1][1] == 'std_msgs/msg/Header'


def header_stamp_ns(data: bytes) -> int:
    """The header stamp [ns] in the CDR bytes of a stamped message: after the 4-byte encapsulation header,
    int32 sec and uint32 nanosec. struct.error or IndexError if `data` is too short."""
    sec, nanosec = struct.unpack_from(_STAMP_FORMATS[data[1] & 1], data, 4)
    return sec * _NS + nanosec


def _median_step(steps: Any) -> float:
    return float(np.median(steps))


def _is_gap(step: Any, median_step: float) -> Any:
    """The gap rule, for one step [ns] or an array of them."""
    return step > GAP_FACTOR * median_step


def _make_gap(start_ns: int, end_ns: int, median_step: float) -> Gap:
    """A gap between two stamps: the whole median steps in it, less the one that arrived, are missing."""
    return Gap(int(start_ns), int(end_ns), max(1, round((end_ns - start_ns) / median_step) - 1))


def stamp_gaps(stamps_ns: Any) -> list[Gap]:
    """The gaps in a periodic stream's header stamps [ns], in order: steps longer than GAP_FACTOR times the
    median step. Repeated stamps (zero steps) and stamps that go backwards (a new run) are not gaps; with fewer
    than MIN_STEPS positive steps the period is unknown and nothing is a gap."""
    stamps = np.asarray(stamps_ns, np.int64)
    steps = np.diff(stamps)
    positive = steps[steps > 0]
    if len(positive) < MIN_STEPS:
        return []
    median = _median_step(positive)
    return [_make_gap(stamps[k], stamps[k + 1], median) for k in np.flatnonzero(_is_gap(steps, median))]


def stamp_runs(stamps_ns: Any) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of the runs in a stream's stamps: a run ends where the stamps go backwards
    (a restarted publisher; sim_node starts every run at t = 0)."""
    stamps = np.asarray(stamps_ns, np.int64)
    bounds = [0, *(np.flatnonzero(np.diff(stamps) < 0) + 1).tolist(), len(stamps)]
    return list(zip(bounds[:-1], bounds[1:], strict=True)) if len(stamps) else []


def _distinct(stamps: np.ndarray) -> np.ndarray:
    """Mask of the stamps that differ from the one before (drops the lockstep hand-shake's repeats)."""
    return np.concatenate([[True], np.diff(stamps) != 0]) if len(stamps) else np.zeros(0, bool)


class GapTracker:
    """`stamp_gaps` one stamp at a time, cheap enough for a recorder at 1 kHz (a few operations a stamp).

    The median step is taken from the first MIN_STEPS positive steps (the gaps among them are judged then) and
    refreshed from every block of `window` positive steps after that. Repeated stamps are ignored; a stamp that
    goes backwards counts as a restart (a new run), not a gap. For a periodic stream the gaps are those of
    `stamp_gaps` over the same stamps.
    """

    def __init__(self, window: int = 256) -> None:
        self.window = window
        self.gaps = 0
        self.missing = 0  # messages missing in all gaps
        self.largest: Gap | None = None
        self.restarts = 0
        self._last: int | None = None
        self._median = 0.0
        self._block: list[int] = []
        self._pending: list[tuple[int, int]] = []  # steps seen before the period is known

    def add(self, stamp_ns: int) -> list[Gap]:
        """Take the next stamp [ns]; return the gaps it reveals (almost always none)."""
        last, self._last = self._last, stamp_ns
        if last is None or stamp_ns == last:
            return []
        if stamp_ns < last:
            self.restarts += 1
            return []
        step = stamp_ns - last
        block = self._block
        block.append(step)
        if self._median:
            if len(block) >= self.window:
                self._median = _median_step(block)
                block.clear()
            return self._count([(last, stamp_ns)]) if _is_gap(step, self._median) else []
        self._pending.append((last, stamp_ns))
        if len(block) < MIN_STEPS:
            return []
        self._median = _median_step(block)
        pending, self._pending = self._pending, []
        return self._count([(a, b) for a, b in pending if _is_gap(b - a, self._median)])

    def _count(self, spans: list[tuple[int, int]]) -> list[Gap]:
        gaps = [_make_gap(start, end, self._median) for start, end in spans]
        for gap in gaps:
            self.gaps += 1
            self.missing += gap.missing
            if self.largest is None or gap.duration > self.largest.duration:
                self.largest = gap
        return gaps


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

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Which rows of CDR bytes (n x size) have this shape: such a message decodes, whatever its values."""
        return (rows[:, self.fixed_columns] == self.template[self.fixed_columns]).all(axis=1)

    def unpack(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For rows of CDR bytes (n x size): which have this shape, their stamps [ns] and values (n x n_values)."""
        n = len(rows)
        matches = self.matches(rows)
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


def _layout_like(msgtype: str, msg: Any) -> _CdrLayout | None:
    """The byte template of messages shaped like the deserialized `msg`, for the suite's three types (one with
    another shape, e.g. a frame id or a second trajectory point, just does not match it)."""
    if msgtype == TOPICS[JOINT_STATES]:
        sizes = (len(msg.position), len(msg.velocity), len(msg.effort))
        return _joint_state_layout(tuple(msg.name), sizes, msg.header.frame_id)
    if msgtype == TOPICS[COMMANDS]:
        return _float64_array_layout(len(msg.data))
    if msgtype == TOPICS[REFERENCE]:
        return _joint_trajectory_layout(tuple(msg.joint_names))
    return None


def _undecodable(datas: Sequence[bytes], msgtype: str) -> list[tuple[int, str]]:
    """Which of `datas` (CDR bytes of `msgtype`) do not deserialize with the typestore, and why (one line).

    Messages shaped like the first decodable one are checked in bulk against its byte template (all its bytes
    but the stamp and float64 values); the others are deserialized one by one.
    """
    bad: list[tuple[int, str]] = []
    layout = None
    for k, data in enumerate(datas):
        try:
            layout = _layout_like(msgtype, TYPESTORE.deserialize_cdr(data, msgtype))
            break
        except _DECODE_ERRORS as error:
            bad.append((k, _one_line(error)))
    rest = np.arange(len(bad) + 1, len(datas))
    if layout is not None and len(rest):
        same = rest[np.fromiter((len(datas[k]) for k in rest), np.int64, len(rest)) == layout.size]
        rows = np.frombuffer(b''.join(datas[k] for k in same), np.uint8).reshape(len(same), layout.size)
        rest = np.setdiff1d(rest, same[layout.matches(rows)], assume_unique=True)
    for k in rest.tolist():
        try:
            TYPESTORE.deserialize_cdr(datas[k], msgtype)
        except _DECODE_ERRORS as error:
            bad.append((k, _one_line(error)))
    return bad


_CHUNK_CRC_OFFSET = 1 + 8 + 3 * 8  # in a chunk record: opcode, length, start/end time, size, then the uint32 CRC


def _harden_chunks(storage: Any) -> Callable[[], bool]:
    """Make rosbags' McapWriter `storage` write chunks that can be read on their own.

    Its close_chunk() writes the chunk record from the chunk's in-memory records and starts a new chunk. Here
    the CRC-32 of those records is computed first and written into the record's header afterwards (rosbags
    writes 0, "not computed"), and the new chunk begins with every schema and channel so far (rosbags writes
    them once, into the chunk open when a topic is added: a damaged first chunk, in a file without its
    summary, would leave every later message without its topic and type; they cost ~2 kB a chunk). Returns a
    test for "the open chunk holds only those repeats" (close() then drops it instead of writing it).
    """
    close_chunk = storage.close_chunk
    repeats_end = -1

    def close_chunk_hardened() -> None:
        nonlocal repeats_end
        with storage.chunk.bio.getbuffer() as records:
            crc = zlib.crc32(records)
        start = storage.bio.tell()
        close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(start + _CHUNK_CRC_OFFSET)
        storage.bio.write(struct.pack('<I', crc))
        storage.bio.seek(end)
        for schema in storage.schemas:
            write_schema(storage.chunk.bio, schema)
        for channel in storage.channels:
            write_channel(storage.chunk.bio, channel, storage.schemas)
        repeats_end = storage.chunk.bio.tell()

    storage.close_chunk = close_chunk_hardened
    return lambda: not storage.chunk.msgs and storage.chunk.bio.tell() == repeats_end


class BagWriter:
    """A new rosbag2 bag directory (metadata.yaml version 9, one MCAP file); a context manager.

    Every chunk carries the CRC-32 of its records, so readers detect a damaged chunk, and the schemas and
    channels, so each intact chunk can be recovered on its own.

    With `flush_period` (s) the open chunk is closed and the file flushed to the OS at least that often while
    messages are written (and whenever `flush()` is called), so kill -9 loses at most that much; None keeps
    rosbags' 1 MiB chunks (offline writing). Leaving the context closes the bag (MCAP summary, metadata.yaml),
    also when the body raised, so what was written stays readable.
    """

    def __init__(self, path: str | Path, flush_period: float | None = DEFAULT_FLUSH_PERIOD) -> None:
        self.path = Path(path)
        self.flush_period = flush_period
        self.counts: dict[str, int] = {}
        self.flushed: dict[str, int] = {}  # counts at the last flush: on disk, whatever happens next
        self._connections: dict[str, RosbagsConnection] = {}
        self._writer: Writer | None = None
        self._next_flush = math.inf
        self._only_repeats: Callable[[], bool] = lambda: False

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
        if not all(hasattr(storage, name) for name in ('chunk', 'close_chunk', 'bio', 'schemas', 'channels')):
            writer.abort()
            raise BagError('this rosbags version has no McapWriter.close_chunk: crash-safe flushing and chunk '
                           'CRCs need rosbags 0.11 (see constraints.txt)')
        self._only_repeats = _harden_chunks(storage)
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
        self.counts[topic] = self.flushed[topic] = 0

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
        self.flushed = dict(self.counts)
        self._schedule_flush()

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; a closed writer ignores further close() calls."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        if self._only_repeats():  # no message since the last chunk: no chunk of repeated definitions alone
            writer.storage.chunk.bio = BytesIO()
        try:
            writer.close()
        except (WriterError, OSError) as error:
            with suppress(WriterError, OSError):  # its file's buffer fails again (a full disk): closed anyway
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
    stamps = stamps_of(t)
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
    return _write_streams(path, streams, stamps)


@contextmanager
def whole_bag(path: str | Path) -> Iterator[Path]:
    """irb_common.outputs.whole_output for a new bag directory: yields where to write it (under a temporary
    name), renames it onto `path` when the body ends cleanly, removes it otherwise; BagError (one line) when
    `path` exists or cannot be written."""
    temporary = None
    try:
        with whole_output(path, DIRECTORY) as temporary:
            yield temporary
    except (OutputError, BagError) as error:  # named by the bag's own name, not the temporary one
        text = str(error) if temporary is None else str(error).replace(str(temporary), str(path))
        raise BagError(text) from None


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
    layout = _joint_state_layout(names, (len(names), 0 if qd is None else len(names), len(names)))
    return _write_streams(path, {JOINT_STATES: layout.pack(np.hstack(columns), stamps)}, stamps)


# -- MCAP records: one pass over a file that may be damaged or cut short -----------------------------------------
_MAGIC = b'\x89MCAP0\r\n'
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_FOOTER_RECORD = 1 + 8 + 20  # opcode, length, summary start, summary offset start, CRC
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8  # a chunk body's fields besides its compression name and records
_PAST_END = 'a record that runs past the end of the file'
_COMPRESSIONS = (b'', b'zstd', b'lz4')
# What parsing damaged bytes with mcap's record classes raises (CRCValidationError is a ValueError).
_PARSE_ERRORS = (McapError, struct.error, ValueError, EOFError, OverflowError, MemoryError, IndexError, KeyError,
                 RuntimeError, ZstdError)


def _u64(view: Any, offset: int) -> int:
    return int.from_bytes(view[offset:offset + 8], 'little')


class _DamageError(Exception):
    """A damaged place in an MCAP file; str() says what and where. `lost`: messages per channel id, when known."""

    def __init__(self, reason: str, offset: int | None = None, lost: Counter | None = None) -> None:
        super().__init__(reason if offset is None else f'{reason} at byte {offset}')
        self.reason, self.offset, self.lost = reason, offset, lost


def _chunk_records(body: bytes) -> tuple[list[Any], bool]:
    """The records of a chunk record's body, and whether a CRC vouched for them; _DamageError if it is damaged."""
    stream = ReadDataStream(BytesIO(body))
    try:
        chunk = Chunk.read(stream)
    except _PARSE_ERRORS:
        raise _DamageError('a chunk with a damaged header') from None
    if stream.count != len(body) or (not chunk.compression and len(chunk.data) != chunk.uncompressed_size):
        raise _DamageError('a chunk whose sizes do not add up')
    try:
        return breakup_chunk(chunk, validate_crc=True), chunk.uncompressed_crc != 0
    except CRCValidationError:
        try:
            lost = Counter(r.channel_id for r in breakup_chunk(chunk) if isinstance(r, Message))
        except _PARSE_ERRORS:
            lost = None
        raise _DamageError('a chunk that fails its CRC check', lost=lost) from None
    except _PARSE_ERRORS:
        raise _DamageError('a chunk with damaged records') from None


class _McapScan:
    """One pass over the records of an MCAP file (`batches()`), damaged or not.

    It yields the messages of every intact chunk in file order, a list a chunk, and collects the schemas and
    channels, both those inside chunks (covered by the chunk CRC) and those of the summary section. A strict
    scan raises _DamageError at the first damaged place. A salvaging one notes each in `damage` as (offset,
    resume offset or None, _DamageError) and searches on for the next chunk header whose sizes add up (or the
    summary section the footer points at), so a damaged byte costs at most the chunk it is in, and each
    damaged chunk is reported.
    """

    def __init__(self, path: Path, salvage: bool) -> None:
        self.path = path
        self.salvage = salvage
        self.size = 0
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.summary_schemas: dict[int, Schema] = {}
        self.summary_channels: dict[int, Channel] = {}
        self.damage: list[tuple[int, int | None, _DamageError]] = []
        self.chunks = 0
        self.unchecked_chunks = 0  # chunks without a CRC (written by other tools): checked by decoding only
        self.complete = False  # the file ends with a footer and the closing magic

    def batches(self) -> Iterator[list[Message]]:
        with self.path.open('rb') as stream:
            self.size = self.path.stat().st_size
            if not self.size:
                self._damaged(None, _DamageError('the file is empty', 0))
                return
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as view:
                yield from self._walk(view)

    def topic_of(self, channel_id: int) -> tuple[str, str, str] | None:
        """(topic, message type, offered QoS YAML) of a channel, from the data section first; None if unknown."""
        channel = self.channels.get(channel_id) or self.summary_channels.get(channel_id)
        if channel is None:
            return None
        schema = self.schemas.get(channel.schema_id) or self.summary_schemas.get(channel.schema_id)
        if schema is None:
            return None
        return channel.topic, schema.name, channel.metadata.get('offered_qos_profiles', '')

    def check_summary(self) -> None:
        """_DamageError unless the summary section's schemas and channels are those of the data section."""
        for table, summary, what in ((self.schemas, self.summary_schemas, 'schema'),
                                     (self.channels, self.summary_channels, 'channel')):
            for key, record in summary.items():
                if table.get(key) != record:
                    raise _DamageError(f'the summary\'s {what} {key} disagrees with the data section')

    def _walk(self, view: mmap.mmap) -> Iterator[list[Message]]:
        size = len(view)
        summary = self._summary_start(view)
        offset: int | None = 8
        if view[:8] != _MAGIC:
            offset = self._damaged(view, _DamageError('no MCAP magic', 0), summary)
        while offset is not None and offset < size:
            end = offset + 9 + _u64(view, offset + 1)
            if end > size:
                offset = self._damaged(view, _DamageError(_PAST_END, offset), summary)
                continue
            opcode, body = view[offset], view[offset + 9:end]
            try:
                if opcode == _OP_CHUNK:
                    records, checked = _chunk_records(body)
                    self.chunks += 1
                    self.unchecked_chunks += not checked
                    for record in records:
                        if isinstance(record, Schema | Channel):
                            (self.schemas if isinstance(record, Schema) else self.channels).setdefault(record.id,
                                                                                                        record)
                    yield [record for record in records if isinstance(record, Message)]
                elif opcode == _OP_MESSAGE:
                    yield [Message.read(ReadDataStream(BytesIO(body)), len(body))]
                    self.unchecked_chunks += 1
                elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
                    record = (Schema if opcode == _OP_SCHEMA else Channel).read(ReadDataStream(BytesIO(body)))
                    (self.summary_schemas if opcode == _OP_SCHEMA else self.summary_channels)[record.id] = record
                elif opcode == _OP_FOOTER:
                    if view[end:] != _MAGIC:
                        raise _DamageError('a damaged footer')
                    self.complete = True
                    return
            except _DamageError as damage:
                offset = self._damaged(view, _DamageError(damage.reason, offset, damage.lost), summary)
                continue
            except _PARSE_ERRORS:
                offset = self._damaged(view, _DamageError('a damaged record', offset), summary)
                continue
            offset = end

    def _damaged(self, view: mmap.mmap | None, damage: _DamageError, summary: int | None = None) -> int | None:
        """Raise `damage` (strict), or note it and return where to go on (None: nothing intact follows)."""
        if not self.salvage:
            raise damage
        resume = None if view is None else self._resync(view, (damage.offset or 0) + 1, summary)
        self.damage.append((damage.offset, resume, damage))
        return resume

    def _resync(self, view: mmap.mmap, start: int, summary: int | None) -> int | None:
        """The first offset >= start where a chunk or the summary section begins."""
        position = start
        while (position := view.find(b'\x06', position)) >= 0 and (summary is None or position < summary):
            if self._is_chunk(view, position):
                return position
            position += 1
        return summary if summary is not None and summary >= start else None

    @staticmethod
    def _is_chunk(view: mmap.mmap, offset: int) -> bool:
        """Whether a chunk record's header, with sizes that add up, begins at `offset` (its CRC is judged
        when it is read): the length, compression name and data size fields agree, by chance 1 in 2^64."""
        length = _u64(view, offset + 1)
        if length < _CHUNK_FIXED or offset + 9 + length > len(view):
            return False
        name_length = int.from_bytes(view[offset + 37:offset + 41], 'little')
        return (view[offset + 41:offset + 41 + name_length] in _COMPRESSIONS
                and _CHUNK_FIXED + name_length + _u64(view, offset + 41 + name_length) == length)

    @staticmethod
    def _summary_start(view: mmap.mmap) -> int | None:
        """Where the footer says the summary section begins; None without an intact footer or summary."""
        footer = len(view) - 8 - _FOOTER_RECORD
        if footer < 8 or view[footer + _FOOTER_RECORD:] != _MAGIC or view[footer] != _OP_FOOTER:
            return None
        start = _u64(view, footer + 9)
        return start if 8 <= start < footer and _u64(view, footer + 1) == 20 else None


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
            raise BagError(f'{directory}: no metadata.yaml, an interrupted recording? {_recover_hint(directory)}')
        raise BagError(f'{directory}: no metadata.yaml, not a rosbag2 bag')
    return directory


def _recover_hint(directory: Path) -> str:
    """What `irb-bag recover` can do for an unreadable bag; it is suggested only when it has intact data to use."""
    intact = 0
    for file in sorted(directory.glob('*.mcap')):
        with suppress(OSError):
            intact += sum(map(len, _McapScan(file, salvage=True).batches()))
    if intact:
        return f'`irb-bag recover {directory}` rebuilds a bag from the {intact} messages of its intact chunks'
    return 'no intact MCAP chunk is left, so `irb-bag recover` cannot rebuild it'


def latest_bag(root: str | Path) -> Path:
    """The bag directory under `root` completed last (by its metadata.yaml); a recording still open (no
    metadata.yaml yet) does not count."""
    directory = Path(root)
    completed = [meta for meta in directory.glob('*/metadata.yaml') if meta.is_file()] if directory.is_dir() else []
    if not completed:
        raise BagError(f'{directory}: no complete bag (a directory with metadata.yaml) yet')
    return max(completed, key=lambda meta: (meta.stat().st_mtime_ns, meta.parent.name)).parent


def _one_line(error: BaseException) -> str:
    return ' '.join(str(error).split())[:200] or type(error).__name__


@contextmanager
def _bag_errors(directory: Path) -> Iterator[None]:
    """Turn what rosbags raises on a damaged bag into a BagError (with what recover can do about it)."""
    try:
        yield
    except BagError:  # already one line about this bag (a BagError is a ValueError, one of _READ_ERRORS)
        raise
    except _READ_ERRORS as error:
        raise BagError(f'{directory}: unreadable bag ({_one_line(error)}); {_recover_hint(directory)}') from None


def read_topic(path: str | Path, topic: str) -> list[bytes]:
    """The CDR bytes of every message on `topic`, in log-time order."""
    directory = _bag_directory(path)
    with _bag_errors(directory), AnyReader([directory], default_typestore=TYPESTORE) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise BagError(f'{directory}: no topic {topic} in the bag (topics: {topics})')
        return [bytes(raw) for _, _, raw in reader.messages(connections=connections)]


@dataclass(frozen=True)
class RunSpan:
    """One run of a stamped stream: samples start..stop-1 (counted with repeated stamps dropped, as
    read_joint_run counts them) and their first and last stamps [s]."""

    start: int
    stop: int
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def describe(self, index: int) -> str:
        return (f'run {index}: samples {self.start}-{self.stop - 1}, t {self.t_start:.3f}-{self.t_end:.3f} s '
                f'({self.duration:.3f} s)')


def _run_spans(stamps: np.ndarray) -> list[RunSpan]:
    """The runs of distinct stamps [ns] (repeats already dropped)."""
    return [RunSpan(start, stop, stamps[start] / _NS, stamps[stop - 1] / _NS) for start, stop in stamp_runs(stamps)]


def _describe_runs(runs: Sequence[RunSpan], most: int = 4) -> str:
    listed = '; '.join(run.describe(k) for k, run in enumerate(runs[:most]))
    return listed + (f'; and {len(runs) - most} more' if len(runs) > most else '')


def _describe_gaps(gaps: Sequence[Gap]) -> str:
    largest = max(gaps, key=lambda gap: gap.duration)
    return (f'{len(gaps)} gap{"s" * (len(gaps) != 1)} in the header stamps, about {sum(g.missing for g in gaps)} '
            f'messages missing, the largest {largest.duration:.3f} s at t = {largest.start_ns / _NS:.3f} s')


@dataclass(frozen=True, eq=False, kw_only=True)
class _StampedRun:
    """What JointRun and ArmRun say about the run read, besides the samples: the messages dropped because they
    repeated the previous stamp (lockstep hand-shake), the index of the run read among all `runs` of the bag,
    the `gaps` in its stamps (lost messages) and `warnings` saying both in words (also logged)."""

    repeated_stamps: int = 0
    run: int = 0
    runs: tuple[RunSpan, ...] = ()
    gaps: tuple[Gap, ...] = ()
    warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.t)  # every subclass has t


@dataclass(frozen=True, eq=False)
class JointRun(_StampedRun):
    """One joint's samples from /joint_states: t [s] (header stamps), q [rad], qd [rad/s], u [N m] (effort,
    the applied torque), the sampling rate [Hz] estimated from the stamps, and where they came from.

    A bag can hold several runs (the stamps go back, e.g. to 0 when sim_node restarts): `runs` lists them all,
    `run` is the index of the one read. `gaps` are those in its stamps (lost messages); `warnings` says both
    in words (read_joint_run also logs them)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    rate: float
    joint: str
    source: Path


@dataclass(frozen=True, eq=False)
class ArmRun(_StampedRun):
    """n joints' samples from /joint_states, all at once: t [s] (N, header stamps), q [rad], qd [rad/s] (None
    when the bag has no velocities and read_arm_run was told not to require them) and effort [N m] as (N, n)
    arrays with a column per joint of `joints`, the rate [Hz] from the median step, and where they came from;
    `repeated_stamps`, `run`, `runs`, `gaps` and `warnings` as in JointRun."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    effort: np.ndarray | None  # None: the bag has no efforts and read_arm_run was told not to require them
    joints: tuple[str, ...]
    rate: float
    source: Path

    def joint_run(self, joint: str) -> JointRun:
        """One joint of the run as a JointRun (u = its effort)."""
        if joint not in self.joints:
            raise BagError(f'{self.source}: joint {joint} was not read (joints: {", ".join(self.joints)})')
        if self.qd is None:
            raise BagError(f'{self.source}: {JOINT_STATES} has no velocity for {joint}')
        k = self.joints.index(joint)
        return JointRun(self.t, self.q[:, k], self.qd[:, k], self.effort[:, k], self.rate, joint, self.source,
                        **{f.name: getattr(self, f.name) for f in dataclass_fields(_StampedRun)})


_STATE_FIELDS = ('position', 'velocity', 'effort')


def _joint_columns(names: Sequence[str], joints: Sequence[str] | None, source: Path) -> tuple[str, ...]:
    """The joints to read (default all of `names`, the first message's), each once and each in `names`."""
    wanted = tuple(names) if joints is None else tuple(joints)
    if not wanted:
        raise BagError(f'{source}: no joints to read')
    if len(set(wanted)) != len(wanted):
        raise BagError(f'{source}: joints {", ".join(wanted)} name one twice')
    absent = [joint for joint in wanted if joint not in names]
    if absent:
        raise BagError(f'{source}: joint{"s" * (len(absent) > 1)} {", ".join(absent)} '
                       f'{"are" if len(absent) > 1 else "is"} not in {JOINT_STATES} (joints: '
                       f'{", ".join(names) or "none"})')
    return wanted


def _decode_joints(raws: list[bytes], joints: Sequence[str] | None, source: Path,
                   require_velocity: bool, require_effort: bool = True
                   ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray]:
    """The joints read, the fields read (position, velocity unless absent and not required, effort), the stamps
    [ns] (N) and the values (N x fields x joints) of JointState CDR messages.

    The shape of the first message is decoded in bulk with its byte template; messages of another shape
    (other names, order or lengths) are deserialized one by one and matched by name.
    """
    msgtype = TOPICS[JOINT_STATES]
    first = TYPESTORE.deserialize_cdr(raws[0], msgtype)
    names = tuple(first.name)
    wanted = _joint_columns(names, joints, source)
    sizes = (len(first.position), len(first.velocity), len(first.effort))
    fields = tuple(name for name, size, required in zip(_STATE_FIELDS, sizes, (True, require_velocity, require_effort),
                                                         strict=True) if required or size)
    index = [names.index(joint) for joint in wanted]
    for name in fields:
        lacking = [joint for joint, i in zip(wanted, index, strict=True) if i >= sizes[_STATE_FIELDS.index(name)]]
        if lacking:
            raise BagError(f'{source}: {JOINT_STATES} has no {name} for {", ".join(lacking)}'
                           + (' (require_velocity=False reads a bag without velocities)' if name == 'velocity'
                              and not sizes[1] else ''))
    layout = _joint_state_layout(names, sizes, first.header.frame_id)
    starts = dict(zip(_STATE_FIELDS, np.cumsum([0, *sizes[:2]]).tolist(), strict=True))
    columns = np.array([[starts[name] + i for i in index] for name in fields])
    n = len(raws)
    stamps, values = np.zeros(n, np.int64), np.zeros((n, len(fields), len(wanted)))
    same_size = np.fromiter(map(len, raws), np.int64, n) == layout.size
    fast = np.flatnonzero(same_size)
    joined = b''.join(raws) if len(fast) == n else b''.join(raws[k] for k in fast)
    rows = np.frombuffer(joined, np.uint8).reshape(len(fast), layout.size)
    matches, fast_stamps, fast_values = layout.unpack(rows)
    stamps[fast[matches]], values[fast[matches]] = fast_stamps[matches], fast_values[matches][:, columns]
    done = np.zeros(n, bool)
    done[fast[matches]] = True
    for k in np.flatnonzero(~done):
        msg = TYPESTORE.deserialize_cdr(raws[k], msgtype)
        try:
            order = [list(msg.name).index(joint) for joint in wanted]
            values[k] = [getattr(msg, name)[order] for name in fields]
        except (ValueError, IndexError):
            raise BagError(f'{source}: {JOINT_STATES} message {k} has no {", ".join(fields)} for all of '
                           f'{", ".join(wanted)}') from None
        stamps[k] = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
    return wanted, fields, stamps, values


def read_arm_run(path: str | Path, joints: Sequence[str] | None = None, run: int | None = None,
                 require_velocity: bool = True, require_effort: bool = True) -> ArmRun:
    """Read the samples of `joints` (default every joint of the first message, in its order) from a bag's
    /joint_states, all at once: t (N), q, qd, effort (N x n).

    Messages that repeat the previous stamp are dropped, and `run` picks a run, as in read_joint_run. BagError
    (one line) for a joint not in /joint_states, a field (position, velocity, effort) without a value for every
    joint read, a non-finite value in the run read (the first one is named: sample, stamp, field, joint) and a
    run of fewer than 2 samples. A bag written without velocities (an empty velocity field: write_arm_bag with
    qd None) reads with `require_velocity=False`, giving qd None; one without efforts (a position-controlled
    robot's driver: egm_driver_node) with `require_effort=False`, giving effort None.
    """
    directory = _bag_directory(path)
    raws = read_topic(directory, JOINT_STATES)
    if len(raws) < 2:
        raise BagError(f'{directory}: {len(raws)} messages on {JOINT_STATES}, a run needs at least 2')
    with _bag_errors(directory):
        wanted, fields, stamps, values = _decode_joints(raws, joints, directory, require_velocity, require_effort)
    keep = _distinct(stamps)
    stamps, values = stamps[keep], values[keep]
    runs = _run_spans(stamps)
    warnings = []
    if run is not None and not 0 <= run < len(runs):
        raise BagError(f'{directory}: no run {run}: {JOINT_STATES} holds {len(runs)} run(s): {_describe_runs(runs)}')
    if len(runs) > 1:
        automatic = run is None
        if run is None:
            run = max(range(len(runs)), key=lambda k: (runs[k].stop - runs[k].start, k))
        warnings.append(f'{directory}: {JOINT_STATES} holds {len(runs)} runs (the stamps go back: a restarted '
                        f'simulator?): {_describe_runs(runs)}; reading run {run}'
                        + (', the longest (run=K reads another)' if automatic else ''))
    chosen = runs[run or 0]
    stamps, values = stamps[chosen.start:chosen.stop], values[chosen.start:chosen.stop]
    if len(stamps) < 2:
        raise BagError(f'{directory}: run {run or 0} of {JOINT_STATES} has {len(stamps)} distinct stamp(s), a run '
                       f'needs at least 2' + (f' ({_describe_runs(runs)})' if len(runs) > 1 else ''))
    where = f'{directory}: {JOINT_STATES}' + (f' run {run}' if len(runs) > 1 else '')
    bad = ~np.isfinite(values)
    if bad.any():
        sample, field, joint = (int(i[0]) for i in np.nonzero(bad))
        raise BagError(f'{where} sample {sample} (t = {stamps[sample] / _NS:.6f} s) has a non-finite '
                       f'{fields[field]} of {wanted[joint]} ({int(bad.any(axis=(1, 2)).sum())} such samples)')
    gaps = stamp_gaps(stamps)
    if gaps:
        warnings.append(f'{where}: {_describe_gaps(gaps)}')
    for warning in warnings:
        _LOG.warning(warning)
    arrays = [stamps / _NS, *(values[:, k].copy() for k in range(len(fields)))]
    for array in arrays:
        array.setflags(write=False)
    t, q, *rest = arrays
    by_field = dict(zip(fields[1:], rest, strict=True))
    qd, effort = by_field.get('velocity'), by_field.get('effort')
    return ArmRun(t, q, qd, effort, wanted, rate=float(_NS / np.median(np.diff(stamps))), source=directory,
                  repeated_stamps=int(np.count_nonzero(~keep)), run=run or 0, runs=tuple(runs), gaps=tuple(gaps),
                  warnings=tuple(warnings))


def read_joint_run(path: str | Path, joint: str = 'joint_6', run: int | None = None) -> JointRun:
    """Read `joint`'s samples from a bag's /joint_states (read_arm_run of that joint alone).

    A message that repeats the previous stamp (sim_node's lockstep hand-shake re-publishes t = 0) is dropped.
    Stamps that go backwards begin a new run (sim_node restarted during the recording): `run` = k reads run k
    (0 the first); None reads the longest (the last of equally long ones) and warns, listing the runs.
    """
    return read_arm_run(path, (joint,), run).joint_run(joint)


@dataclass
class _TopicTally:
    """What one reader saw of a topic: its type, messages, an order-free digest of (log time, bytes) to compare
    readers by, and for a stamped type the header stamps [ns] in file order."""

    msgtype: str
    count: int = 0
    digest: int = 0
    stamps: list[int] | None = None

    def add(self, log_time: int, data: bytes) -> None:
        self.count += 1
        self.digest += zlib.crc32(data) + log_time


def _by_channel(messages: list[Message]) -> Iterator[tuple[int, list[Message]]]:
    """A chunk's messages grouped by channel id, each group in file order."""
    groups: dict[int, list[Message]] = {}
    for message in messages:
        groups.setdefault(message.channel_id, []).append(message)
    return iter(groups.items())


def _check_mcap(directory: Path, file: Path, tallies: dict[str, _TopicTally]) -> tuple[_McapScan, list[int]]:
    """Walk `file` strictly (every chunk's CRC, every message decoded with the typestore) into `tallies`; the scan
    and the log times [ns] of its messages. BagError naming the first damage."""
    scan = _McapScan(file, salvage=False)
    times: list[int] = []
    try:
        for channel_id, messages in (group for batch in scan.batches() for group in _by_channel(batch)):
            described = scan.topic_of(channel_id)
            if described is None:
                raise _DamageError(f'a message on channel {channel_id}, which it never defines')
            topic, msgtype, _ = described
            tally = tallies.get(topic)
            if tally is None:
                if msgtype not in TYPESTORE.types:
                    raise BagError(f'{directory}: {topic} has type {msgtype}, not a ROS 2 Jazzy type: cannot check it')
                tally = tallies[topic] = _TopicTally(msgtype, stamps=[] if is_stamped(msgtype) else None)
            bad = _undecodable([message.data for message in messages], msgtype)
            if bad:
                raise _DamageError(f'a {topic} message that does not decode as {msgtype} ({bad[0][1]})')
            for message in messages:
                tally.add(message.log_time, message.data)
                times.append(message.log_time)
            if tally.stamps is not None:
                tally.stamps.extend(header_stamp_ns(message.data) for message in messages)
        if not scan.complete:
            raise _DamageError('no MCAP summary at the end (cut short?)', scan.size)
        scan.check_summary()
    except _DamageError as damage:
        raise BagError(f'{directory}: corrupt bag: {file.name} has {damage}; {_recover_hint(directory)}') from None
    for channel_id in scan.channels:
        described = scan.topic_of(channel_id)
        if described is not None and described[0] not in tallies and described[1] in TYPESTORE.types:
            tallies[described[0]] = _TopicTally(described[1], stamps=[] if is_stamped(described[1]) else None)
    return scan, times


def _check_index(directory: Path, tallies: dict[str, _TopicTally]) -> None:
    """BagError unless what rosbags reads through the MCAP index (and read_joint_run with it) is the data."""
    indexed: dict[str, _TopicTally] = {}
    with _bag_errors(directory), AnyReader([directory], default_typestore=TYPESTORE) as reader:
        for connection in reader.connections:
            indexed.setdefault(connection.topic, _TopicTally(connection.msgtype))
        for connection, log_time, raw in reader.messages():
            indexed[connection.topic].add(log_time, bytes(raw))
    for topic in sorted(set(indexed) | set(tallies)):
        index, data = indexed.get(topic), tallies.get(topic)
        if index is None or data is None or (index.msgtype, index.count, index.digest) != (
                data.msgtype, data.count, data.digest):
            seen = [f'{tally.count} {tally.msgtype} messages' if tally else 'no such topic' for tally in (index, data)]
            raise BagError(f'{directory}: corrupt bag: its MCAP index disagrees with its data ({topic}: the index '
                           f'gives {seen[0]}, the data holds {seen[1]}); {_recover_hint(directory)}')


def _check_metadata(directory: Path, metadata: dict[str, Any], tallies: dict[str, _TopicTally]) -> None:
    """BagError unless metadata.yaml lists the topics, types and message counts the MCAP data holds."""
    with _bag_errors(directory):
        listed = {entry['topic_metadata']['name']: (entry['topic_metadata']['type'], int(entry['message_count']))
                  for entry in metadata.get('topics_with_message_count') or []}
    held = {topic: (tally.msgtype, tally.count) for topic, tally in tallies.items()}
    if listed != held:
        topic = min(topic for topic in set(listed) | set(held) if listed.get(topic) != held.get(topic))
        said = [f'{entry[1]} {entry[0]} messages' if entry else 'no such topic'
                for entry in (listed.get(topic), held.get(topic))]
        raise BagError(f'{directory}: metadata.yaml disagrees with the MCAP data ({topic}: metadata.yaml lists '
                       f'{said[0]}, the data holds {said[1]}); {_recover_hint(directory)}')


def bag_info(path: str | Path) -> dict[str, Any]:
    """What is in a bag, after checking all of it: path, storage, version, files, size [bytes], chunks (and how
    many had no CRC to check), message count, start, end [ns, log time], duration [s], and per topic its type and
    count, and for stamped types the gaps (`Gap`s) and runs (`RunSpan`s) of its header stamps.

    BagError (one line, saying whether `irb-bag recover` can help) for a corrupt bag: a chunk that fails its CRC,
    a message that does not decode, an index or a metadata.yaml that disagrees with the data; and for a bag
    without messages."""
    directory = _bag_directory(path)
    with _bag_errors(directory):
        metadata = yaml.safe_load((directory / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        files = [directory / Path(str(name)).name for name in metadata.get('relative_file_paths', [])]
    if not files or not all(file.is_file() for file in files):
        raise BagError(f'{directory}: metadata.yaml names {", ".join(f.name for f in files) or "no"} file(s), '
                       f'not all of them in the directory')
    tallies: dict[str, _TopicTally] = {}
    chunks = unchecked = 0
    times: list[int] = []
    for file in files:
        scan, file_times = _check_mcap(directory, file, tallies)
        chunks, unchecked, times = chunks + scan.chunks, unchecked + scan.unchecked_chunks, times + file_times
    if not times:
        raise BagError(f'{directory}: the bag holds no messages')
    _check_index(directory, tallies)
    _check_metadata(directory, metadata, tallies)
    topics: dict[str, dict[str, Any]] = {}
    for topic in sorted(tallies):
        tally = tallies[topic]
        topics[topic] = {'type': tally.msgtype, 'count': tally.count}
        if tally.stamps is not None:
            stamps = np.array(tally.stamps, np.int64)
            stamps = stamps[_distinct(stamps)]
            topics[topic].update(gaps=stamp_gaps(stamps), runs=_run_spans(stamps))
    start, end = min(times), max(times)
    return {'path': str(directory), 'storage': metadata.get('storage_identifier', ''),
            'version': metadata.get('version'), 'files': [file.name for file in files],
            'size_bytes': sum(file.stat().st_size for file in files), 'chunks': chunks, 'unchecked_chunks': unchecked,
            'message_count': len(times), 'start_ns': start, 'end_ns': end, 'duration': (end - start) / _NS,
            'topics': topics}


def _wall_date(stamp_ns: int) -> str:
    """', from YYYY-MM-DD HH:MM:SS UTC' for a wall-clock log time (after 2001), '' for simulated time."""
    if stamp_ns < 10**9 * _NS:
        return ''
    return ', from ' + datetime.fromtimestamp(stamp_ns / _NS, tz=UTC).strftime('%Y-%m-%d %H:%M:%S UTC')


def format_bag_info(info: dict[str, Any]) -> str:
    """bag_info as readable text: a summary, one line per topic with its type, count and rate, then the gaps and
    runs of the header stamps of stamped topics."""
    duration = info['duration']
    unchecked = info['unchecked_chunks']
    lines = [f'bag:       {info["path"]}',
             f'storage:   {info["storage"]} (rosbag2 version {info["version"]}), {len(info["files"])} file(s), '
             f'{info["size_bytes"] / 1e6:.1f} MB, {info["chunks"]} chunk{"s" * (info["chunks"] != 1)}'
             + (f' ({unchecked} without a CRC: checked by decoding only)' if unchecked else ', each CRC-checked'),
             f'duration:  {duration:.3f} s (log time {info["start_ns"] / _NS:.6f} .. {info["end_ns"] / _NS:.6f} s'
             f'{_wall_date(info["start_ns"])})',
             f'messages:  {info["message_count"]}, each decoded', 'topics:']
    width = max(len(name) for name in info['topics'])
    type_width = max(len(topic['type']) for topic in info['topics'].values())
    for name, topic in info['topics'].items():
        rate = f'{(topic["count"] - 1) / duration:8.1f} Hz' if duration > 0 and topic['count'] > 1 else ''
        lines.append(f'  {name:<{width}}  {topic["type"]:<{type_width}}  {topic["count"]:>9} msgs  {rate}'.rstrip())
    stamped = {name: topic for name, topic in info['topics'].items() if topic.get('runs')}
    if stamped:
        lines.append(f'header stamps (gap: a step > {GAP_FACTOR:g} x the median step; run: until the stamps go back):')
    for name, topic in stamped.items():
        gaps, runs = topic['gaps'], topic['runs']
        lines.append(f'  {name:<{width}}  ' + (_describe_gaps(gaps) if gaps else 'no gaps')
                     + (f'; {len(runs)} runs: {_describe_runs(runs)}' if len(runs) > 1 else '; 1 run'))
    return '\n'.join(lines) + '\n'


# -- recovery ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Recovery:
    """What recover_bag did: the bag it wrote, the messages kept and dropped per topic, and each problem in
    the source as one line (where, what, what was lost). `dropped` counts what could be counted in the damaged
    data (messages of a chunk that fails its CRC, by topic, 'unknown' for a damaged channel id; an estimate,
    as the damage can hide records) and the messages that do not decode; `uncounted` is the number of damaged
    places (a record cut short, damaged framing) whose messages could not be counted at all. `listed` is what
    the source's metadata.yaml says it held, when it has one: then the loss is exact."""

    path: Path
    kept: dict[str, int]
    dropped: dict[str, int]
    problems: tuple[str, ...]
    uncounted: int = 0
    listed: dict[str, int] | None = None

    def summary(self) -> str:
        """The recovery in words: kept, dropped, one line per problem."""
        if self.listed is None:
            lines = [f'kept {sum(self.kept.values())} messages ('
                     + ', '.join(f'{topic} {count}' for topic, count in self.kept.items()) + ')']
        else:
            lines = [f'kept {sum(self.kept.values())} of the {sum(self.listed.values())} messages metadata.yaml '
                     'lists (' + ', '.join(f'{topic} {self.kept.get(topic, 0)} of {count}'
                                           for topic, count in self.listed.items()) + ')']
        if self.dropped:
            lines.append(f'dropped about {sum(self.dropped.values())} messages that were damaged or undecodable ('
                         + ', '.join(f'{topic} {count}' for topic, count in self.dropped.items()) + ')'
                         + (f', and those of {self.uncounted} damaged places that cannot be counted'
                            if self.uncounted else ''))
        lines += [f'  {problem}' for problem in self.problems] or ['nothing was damaged: every message was kept']
        return '\n'.join(lines) + '\n'


@dataclass
class _Salvage:
    """recover_bag's bookkeeping while it copies what is intact into `writer`."""

    writer: BagWriter
    kept: dict[str, _TopicTally] = field(default_factory=dict)
    dropped: Counter = field(default_factory=Counter)
    problems: list[str] = field(default_factory=list)
    undecodable: dict[str, list[Any]] = field(default_factory=dict)  # topic -> [count, first reason]
    uncounted: int = 0

    def add_topic(self, topic: str, msgtype: str, qos: str) -> bool:
        """Declare `topic` in the output once; False if its type is not one the typestore can check."""
        if topic in self.kept:
            return True
        if msgtype not in TYPESTORE.types:
            return False
        try:
            profiles = parse_qos(qos) if qos else ()
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            profiles = ()
        self.writer.add_topic(topic, msgtype, profiles)
        self.kept[topic] = _TopicTally(msgtype)
        return True

    def take(self, topic: str, msgtype: str, qos: str, messages: list[Message]) -> None:
        """Write the `messages` of `topic` that decode as `msgtype`; count the others as dropped."""
        if self.add_topic(topic, msgtype, qos):
            bad = _undecodable([message.data for message in messages], msgtype)
        else:
            bad = [(k, f'{msgtype} is not a ROS 2 Jazzy type') for k in range(len(messages))]
        if bad:
            self.dropped[topic] += len(bad)
            self.undecodable.setdefault(topic, [0, bad[0][1]])[0] += len(bad)
        skip = {k for k, _ in bad}
        for k, message in enumerate(messages):
            if k not in skip:
                self.writer.write(topic, message.log_time, message.data)
                self.kept[topic].add(message.log_time, message.data)

    def copy(self, file: Path) -> None:
        """Copy the decodable messages of `file`'s intact chunks, and note its damage."""
        scan = _McapScan(file, salvage=True)
        orphans: list[tuple[int, list[Message]]] = []  # channels defined later (in the summary) or nowhere
        for channel_id, messages in (group for batch in scan.batches() for group in _by_channel(batch)):
            described = scan.topic_of(channel_id)
            if described is None:
                orphans.append((channel_id, messages))
            else:
                self.take(*described, messages)
        unknown: Counter = Counter()
        for channel_id, messages in orphans:
            described = scan.topic_of(channel_id)
            if described is None:
                unknown[channel_id] += len(messages)
            else:
                self.take(*described, messages)
        for channel_id in scan.channels:  # topics without messages stay in the bag
            described = scan.topic_of(channel_id)
            if described is not None:
                self.add_topic(*described)
        for channel_id, count in unknown.items():
            self.dropped[f'channel {channel_id}'] += count
            self.problems.append(f'{file.name}: {count} messages on channel {channel_id}, whose definition was '
                                 'in a damaged part of the file')
        for offset, resume, damage in scan.damage:
            self.problems.append(f'{file.name}: {self._describe(scan, offset, resume, damage)}')

    def _describe(self, scan: _McapScan, offset: int, resume: int | None, damage: _DamageError) -> str:
        if damage.reason == _PAST_END:
            reason = ('the file ends inside a record (cut short by a crash?)' if resume is None else
                      'a record with a damaged length (it runs past the end of the file)')
        else:
            reason = damage.reason
        if not scan.size:
            return reason
        where = f'bytes {offset}-{(scan.size if resume is None else resume) - 1}: {reason}'
        if damage.lost is None:
            self.uncounted += 1
            return f'{where}: the messages in it are lost'
        lost: Counter = Counter()
        for channel_id, count in damage.lost.items():
            described = scan.topic_of(channel_id)
            lost[described[0] if described else 'unknown'] += count
        self.dropped.update(lost)
        return f'{where}: lost about ' + ', '.join(f'{topic} {count}' for topic, count in sorted(lost.items()))

    def result(self, path: Path, listed: dict[str, int] | None) -> Recovery:
        for topic, (count, problem) in self.undecodable.items():
            self.problems.append(f'{topic}: {count} messages do not decode (the first: {problem})')
        return Recovery(path, {topic: tally.count for topic, tally in sorted(self.kept.items())},
                        dict(sorted(self.dropped.items())), tuple(self.problems), self.uncounted, listed)


def _listed_counts(directory: Path) -> dict[str, int] | None:
    """The message count per topic that a bag's metadata.yaml lists; None without a readable one."""
    try:
        metadata = yaml.safe_load((directory / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        return {str(entry['topic_metadata']['name']): int(entry['message_count'])
                for entry in sorted(metadata['topics_with_message_count'], key=lambda e: e['topic_metadata']['name'])}
    except (*_READ_ERRORS, AttributeError):
        return None


def _verify_recovered(target: Path, kept: dict[str, _TopicTally], shown: Path) -> None:
    """BagError (naming `shown`, the output's final name) unless an independent reader (mcap with CRC checks +
    mcap_ros2's decoder) reads back exactly the kept messages, every one decoded, and rosbags opens the bag."""
    found: dict[str, _TopicTally] = {}
    try:
        for file in target.glob('*.mcap'):
            with file.open('rb') as stream:
                reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
                for _, channel, message, _ in reader.iter_decoded_messages(log_time_order=False):
                    found.setdefault(channel.topic, _TopicTally(kept[channel.topic].msgtype)).add(
                        message.log_time, message.data)
        with AnyReader([target], default_typestore=TYPESTORE):
            pass
    except _READ_ERRORS as error:
        raise BagError(f'{shown}: the recovered bag does not read back ({_one_line(error)}), so nothing was '
                       'recovered') from None
    expected = {topic: (tally.count, tally.digest) for topic, tally in kept.items() if tally.count}
    if {topic: (tally.count, tally.digest) for topic, tally in found.items()} != expected:
        raise BagError(f'{shown}: the recovered bag does not hold the messages written to it, so nothing was '
                       'recovered')


def recover_bag(path: str | Path, out: str | Path | None = None) -> Recovery:
    """Rebuild a readable bag (MCAP with summary, metadata.yaml) from the .mcap data in bag directory `path`.

    Every message of an intact chunk (its CRC holds; a chunk cut short by a crash or damaged is dropped) that
    decodes with the typestore is kept; every topic is kept. The result goes to `out` (default: DIR-recovered
    next to DIR), is read back with an independent reader before this returns, and says what was dropped and
    why; the original is only read. BagError (and no output) when nothing intact is left or the output does
    not read back.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise BagError(f'{directory}: no such bag directory')
    files = sorted(directory.glob('*.mcap'))
    if not files:
        raise BagError(f'{directory}: no .mcap file to recover')
    target = Path(out) if out is not None else directory.with_name(directory.name + '-recovered')
    with whole_bag(target) as temporary:
        writer = BagWriter(temporary, flush_period=None).open()
        salvage = _Salvage(writer)
        try:
            for file in files:
                try:
                    salvage.copy(file)
                except OSError as error:
                    raise BagError(f'{file}: cannot read: {error.strerror or error}') from None
            recovery = salvage.result(target, _listed_counts(directory))
            if not sum(recovery.kept.values()):
                found = '; '.join(recovery.problems) or 'no MCAP chunk in the file'
                raise BagError(f'{directory}: nothing intact to recover ({found})')
            writer.close()
            _verify_recovered(temporary, salvage.kept, target)
        except BagError:
            with suppress(BagError):
                writer.close()
            raise  # whole_bag removes what this call wrote
    return recovery
