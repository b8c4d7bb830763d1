"""recorder_node: records topics into rosbag2 MCAP bags, one timestamped bag directory per run.

Subscriptions are raw (the CDR bytes as received are written, never re-serialized: see the shared notes),
reliable with a deep queue. Runs start and stop with the std_srvs/Trigger services ~/start and ~/stop, or with
`autostart` and `duration`. The bag is flushed to disk every `flush_period` s, so kill -9 loses at most that
much (irb_bags.writer); a clean stop or shutdown closes the bag (MCAP summary, metadata.yaml).

Stalls. While the recorder is stopped (SIGSTOP, a VM pause, a swapped-out process) nothing reaches it: a
reliable keep-last publisher holds its last `depth` messages for it and resends them once the recorder asks
again (a round trip after it resumes, measured 0-0.2 s), older ones are gone. The suite's publishers keep
1000 (irb_common.qos.STREAM_QOS: 1.0 s at 1 kHz), so a stall of up to STALL_BOUND (0.8 s) loses nothing and a
stall of S s loses up to (S + 0.2 s) x 1 kHz - 1000 messages (fewer when Fast DDS's shared-memory transport
queued some: up to about 500 more; the measured losses are in docs/bags.md). The subscriptions keep 2000
(`queue_depth`): the publishers' 1000 plus 1 s of new messages while the recorder catches up. What is lost
cannot be prevented here, only reported: the header stamps of stamped topics (JointState, JointTrajectory) are
checked message by message (irb_bags.stamps GapTracker: a step > 1.5 median steps is a gap), and every gap is
logged (WARN), counted in /diagnostics (WARN) and in the ~/stop reply.

A bag that cannot be written (a full disk, a file-size limit) ends the run, not the node: the writer's file is
closed without its summary (what the last flush put on disk stays there, readable by `irb-bag recover`), the
error is logged once and /diagnostics reports ERROR with it, and the failed run's message and flushed counts,
until the next run starts.
"""

from __future__ import annotations

import functools
import importlib
import struct
import sys
import time
from contextlib import suppress
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from irb_bags.cdr import TOPICS, TYPESTORE, header_stamp_ns, is_stamped
from irb_bags.errors import BagError
from irb_bags.stamps import GapTracker
from irb_bags.writer import DEFAULT_FLUSH_PERIOD, BagWriter
from irb_common.diagnostics import ERROR, OK, WARN, diagnostics_publisher, publish_status
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.runner import StoppableNode, run_node
from irb_model.errors import InputError

HOUSEKEEPING_PERIOD = 0.05  # s of wall time: flushes of a stream that has stopped, the duration check
PUBLISHER_DEPTH = 1000  # messages the suite's stream publishers keep for a slow reader (irb_common.qos.STREAM_QOS)
STALL_BOUND = 0.8  # s: a stall of the recorder up to this long at 1 kHz loses nothing (PUBLISHER_DEPTH = 1.0 s,
#                   less the resend round trip after the stall, measured 0-0.2 s)
RESEND_DELAY = 0.2  # s: the longest resend round trip measured (what a stall loses beyond PUBLISHER_DEPTH)
DEFAULT_QUEUE_DEPTH = 2 * PUBLISHER_DEPTH  # the resent backlog plus 1 s of new messages while catching up

_TOPIC_LINES = '\n'.join(f'  {topic} ({msgtype})' for topic, msgtype in TOPICS.items())
SUMMARY = f"""\
Records topics into rosbag2 bags (metadata.yaml version 9, MCAP storage): one directory
ROOT/rosbag2_YYYY_MM_DD-HH_MM_SS per run. Default topics:
{_TOPIC_LINES}

Services (std_srvs/Trigger): ~/start begins a run in a new bag directory, ~/stop closes it (MCAP summary and
metadata.yaml written); both answer with the bag path. Both are idempotent, so a client may resend a request
whose answer was lost: ~/start while recording answers the running bag, ~/stop while stopped the last stop's
answer (one run at a time either way). With autostart a run begins at start-up; with
duration > 0 every run stops after that long (node clock), and an autostarted timed run ends the node.

Log time of a message = the node clock when it arrived (use_sim_time:=true for simulated time); messages are
written as the raw CDR bytes received. Subscriptions are reliable, keep last queue_depth (2000), volatile
(they match the reliable publishers of sim_node and ros2_control). Crash safety: the bag is flushed to disk
every flush_period s of wall time, so kill -9 loses at most the last flush_period of data (measured: at most
0.25 s at 1 kHz); `irb-bag recover DIR` rebuilds a readable bag from what is on disk. A full disk ends
the run, not the node: the file is closed, /diagnostics reports ERROR (with what was flushed) until the next run.

Stalls: a stall of the recorder (SIGSTOP, a VM pause) of up to 0.8 s at 1 kHz loses nothing (the publishers
keep 1000 messages = 1.0 s, less the resend round trip); a longer one of S s loses up to (S + 0.2 s) x 1 kHz -
1000 messages. Such losses are reported:
a step between the header stamps of a stamped topic (JointState, JointTrajectory) longer than 1.5 median
steps is a gap, logged (WARN), counted in /diagnostics (WARN; gaps, largest gap, missing per topic) and in the
~/stop reply. /diagnostics also reports the state, the bag path, and per topic the messages recorded, those on
disk at the last flush, and the publishers seen."""


def parameter_specs() -> list[ParamSpec]:
    return [
        ParamSpec('topics', list(TOPICS), 'topics to record'),
        ParamSpec('types', [f'{topic}={msgtype}' for topic, msgtype in TOPICS.items()],
                  'message type of each topic as TOPIC=TYPE (ROS 2 type names); add entries for other topics'),
        ParamSpec('root', 'bags', 'directory holding one bag directory per run'),
        ParamSpec('autostart', False, 'start a run at start-up (else on ~/start)'),
        ParamSpec('duration', 0.0, 'stop each run after this long, 0 = until ~/stop or shutdown', 's', 0.0, 1e6),
        ParamSpec('flush_period', DEFAULT_FLUSH_PERIOD, 'flush the bag to disk this often (wall time): the most '
                  'data kill -9 can lose', 's', 0.01, 10.0),
        ParamSpec('queue_depth', DEFAULT_QUEUE_DEPTH, 'subscription queue per topic (messages): at least what the '
                  'publishers keep (1000) for a stall to lose nothing', '', 1, 100000),
        ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
    ]


def _message_class(msgtype: str) -> Any:
    """The rclpy message class of a ROS 2 type name like 'sensor_msgs/msg/JointState'."""
    package, _, name = msgtype.rpartition('/')
    try:
        return getattr(importlib.import_module(package.replace('/', '.')), name)
    except (ImportError, AttributeError, ValueError):
        raise InputError(f'message type {msgtype!r} is not available to rclpy') from None


def _topic_types(topics: list[str], entries: list[str]) -> dict[str, str]:
    """Each recorded topic's type from the TOPIC=TYPE entries; InputError names what is wrong."""
    types: dict[str, str] = {}
    for entry in entries:
        topic, separator, msgtype = entry.partition('=')
        if not separator or not topic or not msgtype:
            raise InputError(f'types entry {entry!r} is not TOPIC=TYPE')
        types[topic.strip()] = msgtype.strip()
    if not topics or len(set(topics)) != len(topics):
        raise InputError(f'topics must list at least one topic, each once: {topics}')
    missing = [topic for topic in topics if topic not in types]
    if missing:
        raise InputError(f'no type for {", ".join(missing)}: add TOPIC=TYPE to parameter types')
    for topic in topics:
        if types[topic] not in TYPESTORE.types:
            raise InputError(f'{topic}: {types[topic]!r} is not a ROS 2 Jazzy message type')
    return {topic: types[topic] for topic in topics}


class RecorderNode(StoppableNode):
    """Raw subscriptions feeding a BagWriter while a run is on."""

    def __init__(self) -> None:
        super().__init__('recorder_node')
        p = declare_parameters(self, parameter_specs())
        self.types = _topic_types(p['topics'], p['types'])
        self.root = Path(p['root'])
        self.duration: float = p['duration']
        self.flush_period: float = p['flush_period']
        self.autostart: bool = p['autostart']
        qos = QoSProfile(depth=p['queue_depth'], history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        for topic, msgtype in self.types.items():
            self.create_subscription(_message_class(msgtype), topic, functools.partial(self._on_message, topic),
                                     qos, raw=True)
        self.writer: BagWriter | None = None
        self.run_start_ns = 0
        self.runs = 0
        self.last_bag = ''
        self.last_stop = ''  # the answer of the last ~/stop that closed a run
        self.error = ''
        self.failed: BagWriter | None = None  # the writer of a run a write error ended (its counts are reported)
        self.received = dict.fromkeys(self.types, 0)  # this run's messages per topic
        self._received_at_last_report = dict(self.received)
        self.stamped = [topic for topic, msgtype in self.types.items() if is_stamped(msgtype)]
        self.trackers: dict[str, GapTracker] = {}  # this run's header-stamp gaps per stamped topic
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.diag_pub = diagnostics_publisher(self)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(HOUSEKEEPING_PERIOD, self.flush_period), self._housekeeping, clock=steady)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics, clock=steady)
        self.get_logger().info(f'ready to record {", ".join(self.types)} under {self.root}/')
        if self.autostart:
            try:
                self.start_run()
            except BagError as error:  # start-up error: one line, exit code 2
                raise InputError(str(error)) from None

    # -- runs ---------------------------------------------------------------------------------------------------
    def _new_bag_path(self) -> Path:
        name = time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        path, suffix = self.root / name, 1
        while path.exists():
            suffix += 1
            path = self.root / f'{name}_{suffix}'
        return path

    def start_run(self) -> Path:
        """Open a new bag; BagError if it cannot be created."""
        writer = BagWriter(self._new_bag_path(), self.flush_period).open()
        try:
            for topic, msgtype in self.types.items():
                writer.add_topic(topic, msgtype)
        except BagError:
            writer.close()
            raise
        self.writer = writer
        self.runs += 1
        self.error = ''
        self.failed = None
        self.last_bag = str(writer.path)
        self.received = dict.fromkeys(self.types, 0)
        self._received_at_last_report = dict(self.received)
        self.trackers = {topic: GapTracker() for topic in self.stamped}
        self.run_start_ns = self.get_clock().now().nanoseconds
        self.get_logger().info(f'recording {", ".join(self.types)} to {writer.path}')
        return writer.path

    def stop_run(self) -> str:
        """Close the bag; returns what was recorded, as one line. BagError (after _fail) if it cannot be closed."""
        writer = self.writer
        assert writer is not None
        try:
            writer.close()
        except BagError as error:  # no room for the summary: the run failed, as a failed write ends it
            self._fail(error, close_error=error)
            raise
        self.writer = None
        counts = ', '.join(f'{topic} {count}' for topic, count in writer.counts.items())
        summary = f'{writer.path}: {sum(writer.counts.values())} messages ({counts}); {self._gap_summary()}'
        (self.get_logger().warning if self._gaps() else self.get_logger().info)(f'stopped recording: {summary}')
        return summary

    def _gaps(self) -> dict[str, GapTracker]:
        """This run's stamped topics with gaps."""
        return {topic: tracker for topic, tracker in self.trackers.items() if tracker.gaps}

    def _gap_summary(self) -> str:
        gaps = self._gaps()
        if not gaps:
            return 'no gaps in the header stamps' if self.trackers else 'no stamped topics'
        return 'gaps in the header stamps: ' + ', '.join(
            f'{topic} {t.gaps} (about {t.missing} messages lost, the largest {t.largest.duration:.3f} s)'
            for topic, t in gaps.items() if t.largest is not None)

    def _fail(self, error: BagError, close_error: BagError | None = None) -> None:
        """A bag that cannot be written ends the run; its file is closed, what was flushed stays on disk.
        `close_error`: the close has been tried already and failed so."""
        writer, self.writer = self.writer, None
        if writer is not None:
            if close_error is None:
                try:
                    writer.close()
                except BagError as failed_close:  # no summary (the disk is full): the flushed chunks are intact
                    close_error = failed_close
            self.failed = writer
        flushed = sum(writer.flushed.values()) if writer is not None else 0
        path = writer.path if writer is not None else self.last_bag
        also = f' ({close_error})' if close_error is not None and close_error is not error else ''
        self.error = (f'{error}; recording stopped{also}: {flushed} messages were on disk at the last flush, '
                      f'`irb-bag recover {path}` rebuilds a readable bag of them' if close_error is not None else
                      f'{error}; recording stopped, {path} closed')
        self.get_logger().error(self.error)

    def _on_message(self, topic: str, data: bytes) -> None:
        self.received[topic] += 1
        if self.writer is None:
            return
        try:
            self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        except BagError as error:
            self._fail(error)
            return
        tracker = self.trackers.get(topic)
        if tracker is not None:
            try:
                gaps = tracker.add(header_stamp_ns(data))
            except (struct.error, IndexError):  # too short for a header: nothing to judge
                return
            for gap in gaps:
                self.get_logger().warning(
                    f'{topic}: gap in the header stamps, {gap.start_ns * 1e-9:.3f} -> {gap.end_ns * 1e-9:.3f} s '
                    f'({gap.duration:.3f} s): about {gap.missing} messages lost (this run: {tracker.gaps} gaps, '
                    f'{tracker.missing} messages)', throttle_duration_sec=1.0)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.writer is not None:  # one run at a time; a repeated request (a client resending) is answered alike
            response.success, response.message = True, f'recording to {self.writer.path} (already)'
            return response
        try:
            path = self.start_run()
        except BagError as error:
            response.success, response.message = False, str(error)
        else:
            response.success, response.message = True, f'recording to {path}'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.writer is None:  # stopped already: a repeated request gets the stop's own answer again
            response.success, response.message = (True, f'{self.last_stop} (already)') if self.last_stop else (
                False, 'not recording' + (f' (last bag {self.last_bag})' if self.last_bag else ''))
            return response
        try:
            self.last_stop = f'stopped; {self.stop_run()}'
            response.success, response.message = True, self.last_stop
        except BagError as error:
            response.success, response.message = False, str(error)
        return response

    def _housekeeping(self) -> None:
        if self.writer is None:
            return
        try:
            self.writer.flush_if_due()
        except BagError as error:
            self._fail(error)
            return
        elapsed = (self.get_clock().now().nanoseconds - self.run_start_ns) * 1e-9
        if self.duration > 0.0 and elapsed >= self.duration:
            with suppress(BagError):  # stop_run has reported it (_fail)
                self.stop_run()
            if self.autostart and self.runs == 1:
                self.finished = True

    # -- diagnostics and exit -----------------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        recording = self.writer is not None
        silent = [topic for topic, count in self.received.items() if count == self._received_at_last_report[topic]]
        self._received_at_last_report = dict(self.received)
        gaps = self._gaps()
        if self.error:
            level, message = ERROR, self.error
        elif recording:
            level = WARN if len(silent) == len(self.received) or gaps else OK
            message = f'recording to {self.writer.path}' + (f'; no messages on {", ".join(silent)}' if silent else '')
            message += f'; {self._gap_summary()}' if gaps else ''
        else:
            level, message = OK, 'idle'
        shown = self.writer if recording else self.failed  # idle after a failure: the failed run's counts
        counts = shown.counts if shown is not None else dict.fromkeys(self.types, 0)
        flushed = shown.flushed if shown is not None else dict.fromkeys(self.types, 0)
        values = {'state': 'recording' if recording else 'idle', 'bag': self.last_bag, 'runs': str(self.runs),
                  'flush_period': f'{self.flush_period:g}',
                  **{f'messages {topic}': str(count) for topic, count in counts.items()},
                  **{f'flushed {topic}': str(count) for topic, count in flushed.items()},
                  **{f'publishers {topic}': str(self.count_publishers(topic)) for topic in self.types},
                  'messages total': str(sum(counts.values()))}
        for topic in self.stamped:  # this run's (the last run's when idle)
            tracker = self.trackers.get(topic) or GapTracker()
            values[f'gaps {topic}'] = str(tracker.gaps)
            values[f'largest gap {topic}'] = f'{tracker.largest.duration:.3f} s' if tracker.largest else '0 s'
            values[f'missing {topic}'] = str(tracker.missing)
        publish_status(self, self.diag_pub, 'recorder_node: bag recorder', 'recorder', level, message, values)

    def close(self) -> None:
        """A clean shutdown closes the open bag."""
        if self.writer is not None:
            with suppress(BagError):  # stop_run has reported it (_fail)
                self.stop_run()


def main(argv: list[str] | None = None) -> int:
    return run_node(RecorderNode, 'irb_bags', 'recorder_node', SUMMARY, parameter_specs(), argv)


if __name__ == '__main__':
    sys.exit(main())
