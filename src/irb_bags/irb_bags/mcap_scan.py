"""The independent MCAP record scan: one pass over the records of a file that may be damaged or cut short.

Not rosbags' reader (which needs the summary and index that a crash leaves unwritten) but mcap's record classes,
record by record over a memory map (`McapScan`): every chunk's CRC is checked (a chunk without one, written by
another tool, is checked by decoding only), schemas and channels are collected from the chunks (under their CRC)
and from the summary section. A strict scan (bag_info) raises `DamageError` at the first damaged place; a
salvaging one (recover_bag, the recover hint of a refused bag) notes it and searches on for the next chunk
header whose sizes add up, so a damaged byte costs at most the chunk it is in.
"""

from __future__ import annotations

import mmap
import struct
from collections import Counter
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from zstandard import ZstdError

_MAGIC = b'\x89MCAP0\r\n'
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_FOOTER_RECORD = 1 + 8 + 20  # opcode, length, summary start, summary offset start, CRC
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8  # a chunk body's fields besides its compression name and records
PAST_END = 'a record that runs past the end of the file'
_COMPRESSIONS = (b'', b'zstd', b'lz4')
# What parsing damaged bytes with mcap's record classes raises (CRCValidationError is a ValueError).
_PARSE_ERRORS = (McapError, struct.error, ValueError, EOFError, OverflowError, MemoryError, IndexError, KeyError,
                 RuntimeError, ZstdError)


def _u64(view: Any, offset: int) -> int:
    return int.from_bytes(view[offset:offset + 8], 'little')


class DamageError(Exception):
    """A damaged place in an MCAP file; str() says what and where. `lost`: messages per channel id, when known."""

    def __init__(self, reason: str, offset: int | None = None, lost: Counter | None = None) -> None:
        super().__init__(reason if offset is None else f'{reason} at byte {offset}')
        self.reason, self.offset, self.lost = reason, offset, lost


def _chunk_records(body: bytes) -> tuple[list[Any], bool]:
    """The records of a chunk record's body, and whether a CRC vouched for them; DamageError if it is damaged."""
    stream = ReadDataStream(BytesIO(body))
    try:
        chunk = Chunk.read(stream)
    except _PARSE_ERRORS:
        raise DamageError('a chunk with a damaged header') from None
    if stream.count != len(body) or (not chunk.compression and len(chunk.data) != chunk.uncompressed_size):
        raise DamageError('a chunk whose sizes do not add up')
    try:
        return breakup_chunk(chunk, validate_crc=True), chunk.uncompressed_crc != 0
    except CRCValidationError:
        try:
            lost = Counter(r.channel_id for r in breakup_chunk(chunk) if isinstance(r, Message))
        except _PARSE_ERRORS:
            lost = None
        raise DamageError('a chunk that fails its CRC check', lost=lost) from None
    except _PARSE_ERRORS:
        raise DamageError('a chunk with damaged records') from None


class McapScan:
    """One pass over the records of an MCAP file (`batches()`), damaged or not.

    It yields the messages of every intact chunk in file order, a list a chunk, and collects the schemas and
    channels, both those inside chunks (covered by the chunk CRC) and those of the summary section. A strict
    scan raises DamageError at the first damaged place. A salvaging one notes each in `damage` as (offset,
    resume offset or None, DamageError) and searches on for the next chunk header whose sizes add up (or the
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
        self.damage: list[tuple[int, int | None, DamageError]] = []
        self.chunks = 0
        self.unchecked_chunks = 0  # chunks without a CRC (written by other tools): checked by decoding only
        self.complete = False  # the file ends with a footer and the closing magic

    def batches(self) -> Iterator[list[Message]]:
        with self.path.open('rb') as stream:
            self.size = self.path.stat().st_size
            if not self.size:
                self._damaged(None, DamageError('the file is empty', 0))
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
        """DamageError unless the summary section's schemas and channels are those of the data section."""
        for table, summary, what in ((self.schemas, self.summary_schemas, 'schema'),
                                     (self.channels, self.summary_channels, 'channel')):
            for key, record in summary.items():
                if table.get(key) != record:
                    raise DamageError(f'the summary\'s {what} {key} disagrees with the data section')

    def _walk(self, view: mmap.mmap) -> Iterator[list[Message]]:
        size = len(view)
        summary = self._summary_start(view)
        offset: int | None = 8
        if view[:8] != _MAGIC:
            offset = self._damaged(view, DamageError('no MCAP magic', 0), summary)
        while offset is not None and offset < size:
            end = offset + 9 + _u64(view, offset + 1)
            if end > size:
                offset = self._damaged(view, DamageError(PAST_END, offset), summary)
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
                        raise DamageError('a damaged footer')
                    self.complete = True
                    return
            except DamageError as damage:
                offset = self._damaged(view, DamageError(damage.reason, offset, damage.lost), summary)
                continue
            except _PARSE_ERRORS:
                offset = self._damaged(view, DamageError('a damaged record', offset), summary)
                continue
            offset = end

    def _damaged(self, view: mmap.mmap | None, damage: DamageError, summary: int | None = None) -> int | None:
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


def by_channel(messages: list[Message]) -> Iterator[tuple[int, list[Message]]]:
    """A chunk's messages grouped by channel id, each group in file order."""
    groups: dict[int, list[Message]] = {}
    for message in messages:
        groups.setdefault(message.channel_id, []).append(message)
    return iter(groups.items())
