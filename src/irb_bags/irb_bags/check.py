"""Checking a whole bag before describing it: `bag_info` (irb-bag info) and `format_bag_info`.

A bag passes only when every part agrees: every chunk's CRC holds and every message decodes with the typestore
(the strict MCAP scan, irb_bags.mcap_scan), the index (what rosbags, and so read_joint_run, reads by) holds the
same messages as the data (compared by an order-free digest of log times and bytes, `TopicTally`), and
metadata.yaml lists the topics, types and counts of both. Otherwise a one-line BagError says where and whether
`irb-bag recover` can help. The description adds the gaps and runs of the header stamps of stamped topics
(irb_bags.stamps).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from irb_bags.cdr import NS, TYPESTORE, header_stamp_ns, is_stamped
from irb_bags.directory import bag_directory, bag_errors, read_metadata, recover_hint, rosbags_reader
from irb_bags.errors import BagError
from irb_bags.layout import undecodable
from irb_bags.mcap_scan import DamageError, McapScan, by_channel
from irb_bags.stamps import GAP_FACTOR, describe_gaps, describe_runs, distinct, run_spans, stamp_gaps


@dataclass
class TopicTally:
    """What one reader saw of a topic: its type, messages, an order-free digest of (log time, bytes) to compare
    readers by, and for a stamped type the header stamps [ns] in file order."""

    msgtype: str
    count: int = 0
    digest: int = 0
    stamps: list[int] | None = None

    def add(self, log_time: int, data: bytes) -> None:
        self.count += 1
        self.digest += zlib.crc32(data) + log_time


def _check_mcap(directory: Path, file: Path, tallies: dict[str, TopicTally]) -> tuple[McapScan, list[int]]:
    """Walk `file` strictly (every chunk's CRC, every message decoded with the typestore) into `tallies`; the scan
    and the log times [ns] of its messages. BagError naming the first damage."""
    scan = McapScan(file, salvage=False)
    times: list[int] = []
    try:
        for channel_id, messages in (group for batch in scan.batches() for group in by_channel(batch)):
            described = scan.topic_of(channel_id)
            if described is None:
                raise DamageError(f'a message on channel {channel_id}, which it never defines')
            topic, msgtype, _ = described
            tally = tallies.get(topic)
            if tally is None:
                if msgtype not in TYPESTORE.types:
                    raise BagError(f'{directory}: {topic} has type {msgtype}, not a ROS 2 Jazzy type: cannot check it')
                tally = tallies[topic] = TopicTally(msgtype, stamps=[] if is_stamped(msgtype) else None)
            bad = undecodable([message.data for message in messages], msgtype)
            if bad:
                raise DamageError(f'a {topic} message that does not decode as {msgtype} ({bad[0][1]})')
            for message in messages:
                tally.add(message.log_time, message.data)
                times.append(message.log_time)
            if tally.stamps is not None:
                tally.stamps.extend(header_stamp_ns(message.data) for message in messages)
        if not scan.complete:
            raise DamageError('no MCAP summary at the end (cut short?)', scan.size)
        scan.check_summary()
    except DamageError as damage:
        raise BagError(f'{directory}: corrupt bag: {file.name} has {damage}; {recover_hint(directory)}') from None
    for channel_id in scan.channels:
        described = scan.topic_of(channel_id)
        if described is not None and described[0] not in tallies and described[1] in TYPESTORE.types:
            tallies[described[0]] = TopicTally(described[1], stamps=[] if is_stamped(described[1]) else None)
    return scan, times


def _check_index(directory: Path, tallies: dict[str, TopicTally]) -> None:
    """BagError unless what rosbags reads through the MCAP index (and read_joint_run with it) is the data."""
    indexed: dict[str, TopicTally] = {}
    with bag_errors(directory), rosbags_reader(directory) as reader:
        for connection in reader.connections:
            indexed.setdefault(connection.topic, TopicTally(connection.msgtype))
        for connection, log_time, raw in reader.messages():
            indexed[connection.topic].add(log_time, bytes(raw))
    for topic in sorted(set(indexed) | set(tallies)):
        index, data = indexed.get(topic), tallies.get(topic)
        if index is None or data is None or (index.msgtype, index.count, index.digest) != (
                data.msgtype, data.count, data.digest):
            seen = [f'{tally.count} {tally.msgtype} messages' if tally else 'no such topic' for tally in (index, data)]
            raise BagError(f'{directory}: corrupt bag: its MCAP index disagrees with its data ({topic}: the index '
                           f'gives {seen[0]}, the data holds {seen[1]}); {recover_hint(directory)}')


def _check_metadata(directory: Path, metadata: dict[str, Any], tallies: dict[str, TopicTally]) -> None:
    """BagError unless metadata.yaml lists the topics, types and message counts the MCAP data holds."""
    with bag_errors(directory):
        listed = {entry['topic_metadata']['name']: (entry['topic_metadata']['type'], int(entry['message_count']))
                  for entry in metadata.get('topics_with_message_count') or []}
    held = {topic: (tally.msgtype, tally.count) for topic, tally in tallies.items()}
    if listed != held:
        topic = min(topic for topic in set(listed) | set(held) if listed.get(topic) != held.get(topic))
        said = [f'{entry[1]} {entry[0]} messages' if entry else 'no such topic'
                for entry in (listed.get(topic), held.get(topic))]
        raise BagError(f'{directory}: metadata.yaml disagrees with the MCAP data ({topic}: metadata.yaml lists '
                       f'{said[0]}, the data holds {said[1]}); {recover_hint(directory)}')


def bag_info(path: str | Path) -> dict[str, Any]:
    """What is in a bag, after checking all of it: path, storage, version, files, size [bytes], chunks (and how
    many had no CRC to check), message count, start, end [ns, log time], duration [s], and per topic its type and
    count, and for stamped types the gaps (`Gap`s) and runs (`RunSpan`s) of its header stamps.

    BagError (one line, saying whether `irb-bag recover` can help) for a corrupt bag: a chunk that fails its CRC,
    a message that does not decode, an index or a metadata.yaml that disagrees with the data; and for a bag
    without messages."""
    directory = bag_directory(path)
    with bag_errors(directory):
        metadata = read_metadata(directory)
        files = [directory / Path(str(name)).name for name in metadata.get('relative_file_paths', [])]
    if not files or not all(file.is_file() for file in files):
        raise BagError(f'{directory}: metadata.yaml names {", ".join(f.name for f in files) or "no"} file(s), '
                       f'not all of them in the directory')
    tallies: dict[str, TopicTally] = {}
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
            stamps = stamps[distinct(stamps)]
            topics[topic].update(gaps=stamp_gaps(stamps), runs=run_spans(stamps))
    start, end = min(times), max(times)
    return {'path': str(directory), 'storage': metadata.get('storage_identifier', ''),
            'version': metadata.get('version'), 'files': [file.name for file in files],
            'size_bytes': sum(file.stat().st_size for file in files), 'chunks': chunks, 'unchecked_chunks': unchecked,
            'message_count': len(times), 'start_ns': start, 'end_ns': end, 'duration': (end - start) / NS,
            'topics': topics}


def _wall_date(stamp_ns: int) -> str:
    """', from YYYY-MM-DD HH:MM:SS UTC' for a wall-clock log time (after 2001), '' for simulated time."""
    if stamp_ns < 10**9 * NS:
        return ''
    return ', from ' + datetime.fromtimestamp(stamp_ns / NS, tz=UTC).strftime('%Y-%m-%d %H:%M:%S UTC')


def format_bag_info(info: dict[str, Any]) -> str:
    """bag_info as readable text: a summary, one line per topic with its type, count and rate, then the gaps and
    runs of the header stamps of stamped topics."""
    duration = info['duration']
    unchecked = info['unchecked_chunks']
    lines = [f'bag:       {info["path"]}',
             f'storage:   {info["storage"]} (rosbag2 version {info["version"]}), {len(info["files"])} file(s), '
             f'{info["size_bytes"] / 1e6:.1f} MB, {info["chunks"]} chunk{"s" * (info["chunks"] != 1)}'
             + (f' ({unchecked} without a CRC: checked by decoding only)' if unchecked else ', each CRC-checked'),
             f'duration:  {duration:.3f} s (log time {info["start_ns"] / NS:.6f} .. {info["end_ns"] / NS:.6f} s'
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
        lines.append(f'  {name:<{width}}  ' + (describe_gaps(gaps) if gaps else 'no gaps')
                     + (f'; {len(runs)} runs: {describe_runs(runs)}' if len(runs) > 1 else '; 1 run'))
    return '\n'.join(lines) + '\n'
