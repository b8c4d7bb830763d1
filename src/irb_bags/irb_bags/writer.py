"""Writing a bag crash-safely: `BagWriter` (rosbags' MCAP writer with chunk CRCs and a bounded flush), `whole_bag`.

A bag is a rosbag2 directory: metadata.yaml (version 9) and one MCAP file. rosbags' MCAP writer keeps the open
chunk in memory until it exceeds 1 MiB (hard-coded in `McapWriter.write`) and writes metadata.yaml and the MCAP
summary only at close(). At 1 kHz /joint_states (six joints: 291 bytes per MCAP record) plus commands (59 bytes)
a chunk holds 3.0 s (2.2 s with the 127-byte reference as well), all lost by kill -9; a run shorter than that
leaves nothing. `BagWriter` therefore closes the open chunk and flushes the file to the operating system every
`flush_period` of wall time (default 0.25 s; checked on every write, and by `flush_if_due()`, which
recorder_node also calls every 0.05 s so a stream that stops is flushed too). After kill -9 the file holds every
message the writer had been given up to the last flush: at most `flush_period` (+ 0.05 s once the stream has
stopped) is lost (measured: docs/bags.md). Flushing costs one chunk per period (400 chunks per 100 s). The file
is not fsync'ed: the bound holds for a crashed process, not a crashed operating system.

rosbags writes 0 ("not computed") for every chunk CRC; `BagWriter` writes the CRC-32 of each chunk's records, so
a changed byte in a chunk is detected (by rosbags' reader, mcap's and irb_bags.mcap_scan), and repeats every
schema and channel at the start of each chunk, so an intact chunk can be recovered on its own (recover_bag).
Offline outputs (write_run_bag, write_arm_bag, recover_bag) are written whole or not at all (`whole_bag`).
"""

from __future__ import annotations

import math
import struct
import time
import zlib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from io import BytesIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection as RosbagsConnection
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import write_channel, write_schema

from irb_bags.cdr import TYPESTORE
from irb_bags.errors import BagError
from irb_common.outputs import DIRECTORY, OutputError, whole_output

BAG_VERSION = 9
DEFAULT_FLUSH_PERIOD = 0.25  # s of wall time between chunk flushes: the data lost at most by kill -9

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
