"""Recovering a crashed or damaged bag: `recover_bag` (irb-bag recover) rebuilds a readable bag from what is intact.

The salvaging MCAP scan (irb_bags.mcap_scan) yields the messages of every intact chunk (its CRC holds; after a
damaged record it searches on for the next chunk, so one damaged byte costs at most its chunk); those that
decode with the typestore are copied, with every topic, into a new bag (a BagWriter inside whole_bag). What was
dropped and why is said per topic and per damaged place (`Recovery`), exactly against metadata.yaml when the
source has one. The output is read back by an independent reader (mcap with CRC checks + mcap_ros2 decoding every
message) and opened by rosbags before success is reported; the source is only read.
"""

from __future__ import annotations

from collections import Counter
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader
from mcap.records import Message
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2.metadata import parse_qos

from irb_bags.cdr import TYPESTORE
from irb_bags.check import TopicTally
from irb_bags.directory import READ_ERRORS, read_metadata, rosbags_reader
from irb_bags.errors import BagError, one_line
from irb_bags.layout import undecodable
from irb_bags.mcap_scan import PAST_END, DamageError, McapScan, by_channel
from irb_bags.writer import BagWriter, whole_bag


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
    kept: dict[str, TopicTally] = field(default_factory=dict)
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
        self.kept[topic] = TopicTally(msgtype)
        return True

    def take(self, topic: str, msgtype: str, qos: str, messages: list[Message]) -> None:
        """Write the `messages` of `topic` that decode as `msgtype`; count the others as dropped."""
        if self.add_topic(topic, msgtype, qos):
            bad = undecodable([message.data for message in messages], msgtype)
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
        scan = McapScan(file, salvage=True)
        orphans: list[tuple[int, list[Message]]] = []  # channels defined later (in the summary) or nowhere
        for channel_id, messages in (group for batch in scan.batches() for group in by_channel(batch)):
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

    def _describe(self, scan: McapScan, offset: int, resume: int | None, damage: DamageError) -> str:
        if damage.reason == PAST_END:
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
        metadata = read_metadata(directory)
        return {str(entry['topic_metadata']['name']): int(entry['message_count'])
                for entry in sorted(metadata['topics_with_message_count'], key=lambda e: e['topic_metadata']['name'])}
    except (*READ_ERRORS, AttributeError):
        return None


def _verify_recovered(target: Path, kept: dict[str, TopicTally], shown: Path) -> None:
    """BagError (naming `shown`, the output's final name) unless an independent reader (mcap with CRC checks +
    mcap_ros2's decoder) reads back exactly the kept messages, every one decoded, and rosbags opens the bag."""
    found: dict[str, TopicTally] = {}
    try:
        for file in target.glob('*.mcap'):
            with file.open('rb') as stream:
                reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
                for _, channel, message, _ in reader.iter_decoded_messages(log_time_order=False):
                    found.setdefault(channel.topic, TopicTally(kept[channel.topic].msgtype)).add(
                        message.log_time, message.data)
        with rosbags_reader(target):
            pass
    except READ_ERRORS as error:
        raise BagError(f'{shown}: the recovered bag does not read back ({one_line(error)}), so nothing was '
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
