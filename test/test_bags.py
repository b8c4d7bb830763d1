"""Run bags: offline and live bags read back identically by our reader and two independent ones; kill -9 and
truncation recovery; damaged bags give one-line errors; chunk CRCs, validated recovery; header-stamp gaps (and
a stalled recorder reporting them); bags holding two runs (irb_bags, recorder_node, irb-bag)."""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import signal
import sys
import time
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from fault_table import record
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from std_srvs.srv import Trigger

from irb_bags import (
    COMMANDS,
    JOINT_STATES,
    REFERENCE,
    TOPICS,
    BagError,
    BagWriter,
    Gap,
    GapTracker,
    JointRun,
    bag_info,
    float64_array_cdr,
    header_stamp_ns,
    joint_state_cdr,
    latest_bag,
    read_joint_run,
    recover_bag,
    stamp_gaps,
    write_run_bag,
)
from irb_bags import cli as bag_cli
from irb_bags.cdr import TYPESTORE, is_stamped, joint_trajectory_cdr
from irb_bags.recorder_node import DEFAULT_QUEUE_DEPTH, PUBLISHER_DEPTH, RESEND_DELAY, STALL_BOUND
from irb_bags.stamps import GAP_FACTOR, MIN_STEPS, stamp_runs
from irb_bags.writer import DEFAULT_FLUSH_PERIOD
from irb_common.diagnostics import OK, WARN
from irb_common.observer import Observer
from irb_common.processes import find_executable
from irb_model import JOINT_NAMES

RATE = 1000.0
NS = 1_000_000_000
STEP_NS = round(NS / RATE)


# -- helpers ----------------------------------------------------------------------------------------------------
def synthetic_run(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n samples at 1 kHz of arbitrary (random) joint data; every value differs from every other."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    q, qd, u = rng.normal(size=(3, n)) * [[1.0], [5.0], [50.0]]
    return {'t': t, 'q': q, 'qd': qd, 'u': u}


def counts_by_rosbags(bag: Path) -> Counter:
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        return Counter(connection.topic for connection, _, _ in reader.messages())


def log_times(bag: Path) -> dict[str, np.ndarray]:
    """Each topic's log times (the recorder's reception) [s], in order."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        logged = [(connection.topic, t) for connection, t, _ in reader.messages()]
    return {topic: np.sort([t for name, t in logged if name == topic]) / NS for topic in {name for name, _ in logged}}


def assert_commands_stream_with_the_states(times: dict[str, np.ndarray]) -> None:
    """Once both streams reach the recorder, commands are logged continuously: no stall of the command stream
    beyond the states' own (a pause of the recorder or of the machine stalls both) + 0.5 s (the simulator's
    catch-up limit), to the end. Not one command per state, and no fixed share of them: in real time pd_node's
    depth-10 queues lose states in the simulator's catch-up bursts, and how many it answers is the machine's share
    (a loaded CI machine: 68-70 %)."""
    states, commands = times[JOINT_STATES], times[COMMANDS]
    both_from = max(states[0], commands[0])
    states, commands = states[states >= both_from], commands[commands >= both_from]
    allowed = np.diff(states).max() + 0.5
    assert np.diff(commands).max() < allowed, ('a stall in the recorded commands', np.diff(commands).max(), allowed)
    assert states[-1] - commands[-1] < allowed, ('the commands stopped before the states', states[-1] - commands[-1])


def read_with_mcap(bag: Path, joint: str = 'joint_6') -> tuple[Counter, np.ndarray, np.ndarray]:
    """The mcap library's own indexed reader and ROS 2 decoder: per-topic counts, and `joint`'s JointState
    stamps [ns] and positions in file order."""
    counts: Counter = Counter()
    stamps, positions = [], []
    (mcap_file,) = bag.glob('*.mcap')
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == JOINT_STATES:
                stamps.append(msg.header.stamp.sec * NS + msg.header.stamp.nanosec)
                positions.append(msg.position[list(msg.name).index(joint)])
    return counts, np.array(stamps), np.array(positions)


def assert_readers_agree(bag: Path, run: JointRun | None = None) -> Counter:
    """rosbags AnyReader, mcap + mcap_ros2, bag_info and read_joint_run see the same messages (`run`: what
    read_joint_run(bag) gave the caller already; read here without it)."""
    by_rosbags = counts_by_rosbags(bag)
    by_mcap, stamps, positions = read_with_mcap(bag)
    assert by_rosbags == by_mcap
    assert {topic: entry['count'] for topic, entry in bag_info(bag)['topics'].items() if entry['count']} == by_mcap
    run = read_joint_run(bag) if run is None else run
    first = np.concatenate([[True], np.diff(stamps) != 0])  # read_joint_run drops repeated stamps
    assert len(run) + run.repeated_stamps == by_mcap[JOINT_STATES]
    assert np.array_equal(np.round(run.t * NS), stamps[first]) and np.array_equal(run.q, positions[first])
    return by_mcap


def run_cli(*args: str, capsys) -> tuple[int, str, str]:
    code = bag_cli.main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def call_trigger(observer: Observer, service: str, timeout: float = 60.0) -> Trigger.Response:
    """The recorder's ~/start or ~/stop, resent while unanswered (both are idempotent)."""
    response = observer.call(Trigger, service, Trigger.Request(), timeout)
    assert response is not None, f'{service} did not answer'
    return response


def recorder_count(observer: Observer, topic: str = JOINT_STATES) -> int:
    """Messages on `topic` in the recorder's latest diagnostics (-1 before any)."""
    mine = [d for d in observer.diagnostics if d.name.startswith('recorder_node')]
    return int({kv.key: kv.value for kv in mine[-1].values}[f'messages {topic}']) if mine else -1


# -- offline ----------------------------------------------------------------------------------------------------
def test_bags_package_is_ros_free_but_the_recorder(run_process) -> None:
    code = ('import importlib, pkgutil, sys, irb_bags\n'
            'names = [m.name for m in pkgutil.iter_modules(irb_bags.__path__) if m.name != "recorder_node"]\n'
            'assert {"cdr", "read", "recover", "cli", "csv_import", "torque_merge"} <= set(names), names\n'
            'for name in names:\n'
            '    importlib.import_module(f"irb_bags.{name}")\n'
            'sys.exit("rclpy" in sys.modules)')
    assert run_process([sys.executable, '-c', code], timeout=60).returncode == 0


def test_offline_round_trip_is_exact(tmp_path) -> None:
    run = synthetic_run(3000, seed=1)
    hold = (0.1, -0.2, 0.3, -0.4, 0.5)
    q_d, qd_d, qdd_d = run['q'] + 1.0, run['qd'] - 1.0, 2.0 * run['u']
    bag = write_run_bag(tmp_path / 'run', run['t'], run['q'], run['qd'], run['u'], reference=(q_d, qd_d, qdd_d),
                        hold_positions=hold)
    back = read_joint_run(bag)
    assert back.joint == 'joint_6' and back.source == bag and back.repeated_stamps == 0
    assert np.array_equal(np.round(back.t * NS), np.round(run['t'] * NS))
    for key in ('q', 'qd', 'u'):
        assert np.array_equal(getattr(back, key), run[key]), key
    assert back.rate == pytest.approx(RATE, rel=1e-9)

    # The same bag as a generic ROS reader sees it: held joints, log time = stamp, commands, reference.
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        messages = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    states = [m for topic, _, m in messages if topic == JOINT_STATES]
    assert all(list(m.name) == list(JOINT_NAMES) for m in states)
    assert np.array_equal([m.position[:5] for m in states], np.tile(hold, (len(states), 1)))
    assert not np.any([np.r_[m.velocity[:5], m.effort[:5]] for m in states])
    assert all(t == m.header.stamp.sec * NS + m.header.stamp.nanosec for topic, t, m in messages
               if topic != COMMANDS)
    assert np.array_equal([m.data[0] for topic, _, m in messages if topic == COMMANDS], run['u'])
    points = [m.points[0] for topic, _, m in messages if topic == REFERENCE]
    assert np.array_equal([[p.positions[0], p.velocities[0], p.accelerations[0]] for p in points],
                          np.column_stack([q_d, qd_d, qdd_d]))
    assert assert_readers_agree(bag) == dict.fromkeys(TOPICS, 3000)


def test_messages_of_other_shapes_are_decoded_by_name(tmp_path) -> None:
    # The bulk decoder takes the first message's shape; other joint orders and frame ids go message by message.
    with BagWriter(tmp_path / 'mixed') as writer:
        writer.add_topic(JOINT_STATES, TOPICS[JOINT_STATES])
        for k in range(10):
            order = JOINT_NAMES[::-1] if k % 3 == 0 else JOINT_NAMES
            position = [k + 0.1 * JOINT_NAMES.index(name) for name in order]
            writer.write(JOINT_STATES, k * STEP_NS, joint_state_cdr(
                k * STEP_NS, order, position, np.multiply(position, 2), np.multiply(position, 3),
                frame_id='world' if k == 7 else ''))
    run = read_joint_run(tmp_path / 'mixed')
    expected = np.arange(10) + 0.5  # joint_6 is index 5 of JOINT_NAMES
    assert np.allclose(run.q, expected, rtol=0, atol=1e-12) and np.allclose(run.u, 3 * expected, rtol=0, atol=1e-12)
    assert np.array_equal(np.round(run.t * NS), np.arange(10) * STEP_NS)


def test_repeated_stamps_are_dropped(tmp_path) -> None:
    # sim_node's lockstep hand-shake re-publishes the state at t = 0 until the controller answers.
    stamps = [0, 0, 0, 1, 2, 2, 3]
    bag = write_bag(tmp_path / 'handshake', {JOINT_STATES: [
        joint_state_cdr(k * STEP_NS, JOINT_NAMES, [0.0] * 5 + [k], [0.0] * 6, [0.0] * 6) for k in stamps]})
    run = read_joint_run(bag)
    assert run.repeated_stamps == 3 and np.array_equal(run.q, [0.0, 1.0, 2.0, 3.0])
    assert np.array_equal(np.round(run.t * NS), np.arange(4) * STEP_NS)


def mcap_records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of each top-level record of an MCAP file's bytes, after the 8-byte magic."""
    records, offset = [], 8
    while offset + 9 <= len(data) - 8:
        opcode, length = data[offset], int.from_bytes(data[offset + 1:offset + 9], 'little')
        records.append((offset, opcode, length))
        offset += 9 + length
    return records


def test_damaged_record_length_costs_one_chunk(tmp_path) -> None:
    run = synthetic_run(12_000, seed=6)
    bag = write_run_bag(tmp_path / 'run', **run)
    mcap_file = next(bag.glob('*.mcap'))
    data = bytearray(mcap_file.read_bytes())
    chunks = [offset for offset, opcode, _ in mcap_records(bytes(data)) if opcode == 6]
    assert len(chunks) >= 3
    data[chunks[1] + 1:chunks[1] + 9] = (2**45).to_bytes(8, 'little')  # a length no file holds
    mcap_file.write_bytes(bytes(data))
    (bag / 'metadata.yaml').unlink()
    recovery = recover_bag(bag)
    back = read_joint_run(recovery.path)
    # The recovery searches on after the damaged record: only the second chunk's messages are missing, as one
    # gap in the stamps, and it says where the damage was and what it cost.
    (gap,) = back.gaps
    lost = len(run['t']) - len(back)
    assert 0 < lost < len(run['t']) / 2 and gap.missing == lost
    assert recovery.dropped == {} and len(recovery.problems) == 1
    assert f'bytes {chunks[1]}-{chunks[2] - 1}: a record with a damaged length' in recovery.problems[0]
    stamps = np.round(back.t * NS).astype(np.int64)
    originals = {stamp: k for k, stamp in enumerate(np.round(run['t'] * NS).astype(np.int64))}
    rows = [originals[stamp] for stamp in stamps]
    assert np.array_equal(back.q, run['q'][rows]) and np.array_equal(back.u, run['u'][rows])


def test_latest_bag_is_the_last_completed_one(tmp_path) -> None:
    with pytest.raises(BagError, match='no complete bag'):
        latest_bag(tmp_path)
    run = synthetic_run(10)
    first = write_run_bag(tmp_path / 'b-first', **run)
    second = write_run_bag(tmp_path / 'a-second', **run)
    (tmp_path / 'c-open').mkdir()  # a recording in progress has no metadata.yaml yet
    assert latest_bag(tmp_path) == second and first != second


def test_100k_samples_round_trip(tmp_path) -> None:
    """100 s at 1 kHz with its reference: every value back (the speed: `make bench`, sections 3 and 7)."""
    run = synthetic_run(100_000)
    bag = write_run_bag(tmp_path / 'long', run['t'], run['q'], run['qd'], run['u'],
                        reference=(run['q'], run['qd'], run['u']))
    back = read_joint_run(bag)
    assert np.array_equal(back.u, run['u']) and np.array_equal(back.q, run['q']) and len(back) == 100_000


def truncated_copy(bag: Path, target: Path, keep_bytes: int) -> Path:
    shutil.copytree(bag, target)
    (mcap_file,) = target.glob('*.mcap')
    with mcap_file.open('r+b') as stream:
        stream.truncate(keep_bytes)
    return target


def test_truncated_mcap_is_recoverable(tmp_path, capsys) -> None:
    run = synthetic_run(12_000, seed=2)
    bag = write_run_bag(tmp_path / 'run', run['t'], run['q'], run['qd'], run['u'])
    size = next(bag.glob('*.mcap')).stat().st_size
    chunk = 2**20  # rosbags' chunk size: the file holds several complete chunks
    assert size > 3 * chunk
    for keep in (size - 10, int(1.5 * chunk), int(2.5 * chunk)):
        cut = truncated_copy(bag, tmp_path / f'cut-{keep}', keep)
        original = sha256(next(cut.glob('*.mcap')))
        with pytest.raises(BagError, match='unreadable bag.*irb-bag recover'):
            read_joint_run(cut)
        code, out, err = run_cli('recover', str(cut), capsys=capsys)
        assert code == 0, err
        recovered = cut.with_name(cut.name + '-recovered')
        assert f'recovered {cut} into {recovered}' in out and JOINT_STATES in out
        assert 'the file ends inside a record' in out or 'nothing was damaged' in out
        assert sha256(next(cut.glob('*.mcap'))) == original, 'the original is never modified'
        back = read_joint_run(recovered)
        m = len(back)
        assert 0 < m <= len(run['t'])
        if keep == size - 10:
            assert m == len(run['t']), 'only the summary was cut: every message survives'
        else:
            assert m < len(run['t'])
        # A prefix of the run, value for value, with no gap.
        assert np.array_equal(np.round(back.t * NS), np.round(run['t'][:m] * NS))
        assert np.array_equal(back.q, run['q'][:m]) and np.array_equal(back.u, run['u'][:m])
        counts = assert_readers_agree(recovered, back)
        assert abs(counts[COMMANDS] - counts[JOINT_STATES]) <= 1
    code, _, err = run_cli('recover', str(tmp_path / f'cut-{size - 10}'), capsys=capsys)
    assert code == 2 and 'exists already' in err and err.count('\n') == 1


def write_bag(path: Path, messages: dict[str, list[bytes]]) -> Path:
    with BagWriter(path) as writer:
        for topic, payloads in messages.items():
            writer.add_topic(topic, TOPICS[topic])
            for k, payload in enumerate(payloads):
                writer.write(topic, k * STEP_NS, payload)
    return path


def damaged_bag(kind: str, root: Path) -> Path:
    """A bag that read_joint_run must refuse, of the given kind."""
    bag = root / kind
    good = synthetic_run(50)
    if kind == 'missing':
        return bag
    if kind == 'empty-directory':
        bag.mkdir()
    elif kind == 'no-metadata':
        shutil.copytree(write_run_bag(root / 'good', **good), bag)
        (bag / 'metadata.yaml').unlink()
    elif kind == 'corrupt':
        shutil.copytree(write_run_bag(root / 'good', **good), bag)
        mcap_file = next(bag.glob('*.mcap'))
        mcap_file.write_bytes(np.random.default_rng(3).bytes(mcap_file.stat().st_size))
    elif kind == 'truncated':
        truncated_copy(write_run_bag(root / 'good', **good), bag, 5000)
    elif kind == 'no-messages':
        write_bag(bag, dict.fromkeys(TOPICS, []))
    elif kind == 'wrong-topic':
        write_bag(bag, {COMMANDS: [float64_array_cdr([1.0])] * 5})
    elif kind in ('missing-joint', 'no-effort'):
        names = JOINT_NAMES[:5] if kind == 'missing-joint' else JOINT_NAMES
        write_bag(bag, {JOINT_STATES: [joint_state_cdr(k * STEP_NS, names, [0.0] * len(names),
                                                       [0.0] * len(names), []) for k in range(5)]})
    return bag


BAD_BAGS = [  # kind, what read_joint_run says, whether `irb-bag info` refuses it too
    ('missing', 'no such bag directory', True),
    ('empty-directory', 'no metadata.yaml, not a rosbag2 bag', True),
    ('no-metadata', 'no metadata.yaml, an interrupted recording.*irb-bag recover', True),
    ('corrupt', 'unreadable bag', True),
    ('truncated', 'unreadable bag .*File end magic is invalid', True),
    ('no-messages', '0 messages on /joint_states', True),
    ('wrong-topic', r'no topic /joint_states in the bag \(topics: /effort_controller/commands\)', False),
    ('missing-joint', 'joint joint_6 is not in /joint_states', False),
    ('no-effort', 'has no effort for joint_6', False),
]


@pytest.mark.parametrize(('kind', 'message', 'info_refuses'), BAD_BAGS)
def test_bad_bags_give_one_line_errors(kind, message, info_refuses, tmp_path, capsys) -> None:
    bag = damaged_bag(kind, tmp_path)
    with pytest.raises(BagError, match=message) as raised:
        read_joint_run(bag)
    assert '\n' not in str(raised.value)
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    if info_refuses:
        assert code == 2 and out == '' and err.startswith('irb-bag: ') and err.count('\n') == 1, err
    else:  # a readable bag that holds no joint run: info describes it
        assert code == 0 and 'topics:' in out, err


def test_cli_in_a_process_errors_without_traceback(tmp_path, run_process) -> None:
    bag = damaged_bag('corrupt', tmp_path)
    result = run_process([find_executable('irb-bag'), 'info', str(bag)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stdout == ''
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr, result.stderr
    usage = run_process([find_executable('irb-bag'), 'frobnicate'], capture_output=True, text=True, timeout=60)
    assert usage.returncode == 2 and usage.stderr.count('\n') == 1


def test_info_lists_topics_types_and_counts(tmp_path, capsys) -> None:
    run = synthetic_run(2001)
    bag = write_run_bag(tmp_path / 'run', **run, reference=(run['q'], run['qd'], run['u']))
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 0, err
    for topic, msgtype in TOPICS.items():
        line = next(line for line in out.splitlines() if line.strip().startswith(topic))
        assert msgtype in line and ' 2001 msgs' in line and '1000.0 Hz' in line
    assert 'duration:  2.000 s' in out and 'messages:  6003, each decoded' in out and 'mcap (rosbag2 version 9)' in out
    assert out.count('no gaps; 1 run') == 2, 'two stamped topics'



# -- header stamps: gaps and runs ------------------------------------------------------------------------------
def test_header_stamp_is_read_from_the_raw_bytes() -> None:
    stamp = 1_722_000_123 * NS + 456_789_012
    little = joint_state_cdr(stamp, JOINT_NAMES, [0.0] * 6, [0.0] * 6, [])
    msg = TYPESTORE.deserialize_cdr(little, TOPICS[JOINT_STATES])
    big = bytes(TYPESTORE.serialize_cdr(msg, TOPICS[JOINT_STATES], little_endian=False))
    reference = joint_trajectory_cdr(stamp, ['joint_6'], [1.0], [2.0], [3.0])
    assert header_stamp_ns(little) == header_stamp_ns(big) == header_stamp_ns(reference) == stamp
    assert is_stamped(TOPICS[JOINT_STATES]) and is_stamped(TOPICS[REFERENCE]) and not is_stamped(TOPICS[COMMANDS])


def test_stamp_gaps_count_the_missing_messages() -> None:
    stamps = np.arange(1000) * STEP_NS
    removed = [(100, 101), (300, 350), (600, 617)]  # 1, 50 and 17 messages lost
    kept = np.delete(stamps, np.concatenate([np.arange(a, b) for a, b in removed]))
    expected = [Gap(int(stamps[a - 1]), int(stamps[b]), b - a) for a, b in removed]
    assert stamp_gaps(kept) == expected
    assert [round(gap.duration * RATE) - 1 for gap in expected] == [1, 50, 17]
    # The lockstep hand-shake repeats t = 0: repeated stamps are not steps. Jitter below the factor is no gap.
    assert stamp_gaps(np.r_[[0, 0, 0], kept]) == expected
    jitter = np.cumsum(np.where(np.arange(500) % 2, 0.9, 1.1) * STEP_NS).astype(np.int64)
    assert stamp_gaps(jitter) == []
    # The boundary: a step of exactly GAP_FACTOR median steps is not a gap, one nanosecond more is.
    edge = np.r_[stamps[:20], stamps[19] + GAP_FACTOR * STEP_NS + np.array([0, 1])].astype(np.int64)
    assert stamp_gaps(edge[:-1]) == [] and stamp_gaps(np.delete(edge, -2)) == [Gap(int(stamps[19]), int(edge[-1]), 1)]
    # A restart (the stamps go back) is a new run, not a gap; too few steps to know the period: no verdict.
    restarted = np.r_[stamps[:400], stamps[:300]]
    assert stamp_gaps(restarted) == [] and stamp_runs(restarted) == [(0, 400), (400, 700)]
    assert stamp_gaps(stamps[[0, 1, 5]]) == [] and stamp_runs([]) == []


def test_gap_tracker_finds_what_stamp_gaps_finds() -> None:
    rng = np.random.default_rng(11)
    stamps = np.arange(20_000) * STEP_NS
    holes = np.sort(rng.choice(np.arange(20, 20_000), 40, replace=False))
    lengths = rng.integers(1, 30, 40)
    drop = np.unique(np.concatenate([np.arange(a, min(a + n, 19_999)) for a, n in zip(holes, lengths, strict=True)]))
    kept = np.r_[[0, 0, 0], np.delete(stamps, np.r_[3, 4, 5, drop])]  # a hand-shake, and a gap within MIN_STEPS
    offline = stamp_gaps(kept)
    tracker = GapTracker()
    online = [gap for stamp in kept.tolist() for gap in tracker.add(stamp)]  # its cost: `make bench`, section 7
    assert online == offline and offline[0] == Gap(2 * STEP_NS, 6 * STEP_NS, 3)
    assert tracker.gaps == len(offline) and tracker.missing == sum(g.missing for g in offline) == len(drop) + 3
    assert tracker.largest == max(offline, key=lambda g: g.duration) and tracker.restarts == 0
    assert tracker.add(0) == [] and tracker.restarts == 1, 'a restart is counted, not a gap'
    assert MIN_STEPS > 2


def test_info_and_read_report_gaps(tmp_path, capsys) -> None:
    run = synthetic_run(3000, seed=8)
    keep = np.ones(3000, bool)
    keep[1000:1250] = False  # 250 samples lost
    bag = write_run_bag(tmp_path / 'gap', **{key: value[keep] for key, value in run.items()})
    back = read_joint_run(bag)
    assert back.gaps == (Gap(999 * STEP_NS, 1250 * STEP_NS, 250),)
    (warning,) = back.warnings
    assert 'about 250 messages missing, the largest 0.251 s at t = 0.999 s' in warning
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 0, err
    line = next(line for line in out.splitlines() if line.startswith(f'  {JOINT_STATES}') and 'gap' in line)
    assert '1 gap in the header stamps, about 250 messages missing, the largest 0.251 s' in line
    assert bag_info(bag)['topics'][JOINT_STATES]['gaps'] == [Gap(999 * STEP_NS, 1250 * STEP_NS, 250)]


def two_run_bag(path: Path, lengths: tuple[int, ...] = (2000, 3000), handshake: int = 3) -> Path:
    """/joint_states of sim_node restarted during a recording: each run repeats t = 0 (the lockstep hand-shake)
    `handshake` times, then steps at 1 kHz; joint_6's position is 1000 * run + sample, log times keep rising."""
    messages = []
    for index, length in enumerate(lengths):
        steps = [0] * handshake + list(range(length))
        messages += [joint_state_cdr(k * STEP_NS, JOINT_NAMES, [0.0] * 5 + [1000.0 * index + k], [0.0] * 6,
                                     [0.0] * 6) for k in steps]
    return write_bag(path, {JOINT_STATES: messages})


def test_two_runs_are_split_at_the_restart(tmp_path, capsys, caplog) -> None:
    bag = two_run_bag(tmp_path / 'two')
    with caplog.at_level(logging.WARNING, logger='irb_bags.read'):
        run = read_joint_run(bag)  # the longest: run 1, 3000 samples
    assert run.run == 1 and len(run) == 3000 and [(r.start, r.stop) for r in run.runs] == [(0, 2000), (2000, 5000)]
    assert np.array_equal(run.q, 1000.0 + np.arange(3000)) and np.array_equal(np.round(run.t * NS),
                                                                            np.arange(3000) * STEP_NS)
    assert run.gaps == () and run.rate == pytest.approx(RATE)
    (warning,) = run.warnings
    assert caplog.messages == [warning] and '\n' not in warning
    for part in ('holds 2 runs', 'run 0: samples 0-1999, t 0.000-1.999 s (1.999 s)',
                 'run 1: samples 2000-4999, t 0.000-2.999 s (2.999 s)', 'reading run 1, the longest'):
        assert part in warning, (part, warning)
    first = read_joint_run(bag, run=0)
    assert first.run == 0 and len(first) == 2000 and np.array_equal(first.q, np.arange(2000.0))
    with pytest.raises(BagError, match=r'no run 2: /joint_states holds 2 run\(s\): run 0: samples 0-1999'):
        read_joint_run(bag, run=2)
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 0, err
    assert 'no gaps; 2 runs: run 0: samples 0-1999, t 0.000-1.999 s (1.999 s); run 1: samples 2000-4999' in out
    # Equally long runs: the later one; a run of one distinct stamp cannot be read.
    assert read_joint_run(two_run_bag(tmp_path / 'equal', (50, 50))).run == 1
    with pytest.raises(BagError, match='run 1 of /joint_states has 1 distinct stamp'):
        read_joint_run(two_run_bag(tmp_path / 'short', (50, 1)), run=1)


# -- damage: CRCs, validated recovery --------------------------------------------------------------------------
def chunked_bag(path: Path, n: int, per_chunk: int, seed: int = 0) -> Path:
    """n samples of the three topics at 1 kHz, a chunk closed every `per_chunk` samples (as a recorder's
    flushes do), every message different from every other."""
    run = synthetic_run(n, seed)
    stamps = np.round(run['t'] * NS).astype(np.int64)
    with BagWriter(path, flush_period=None) as writer:
        for topic, msgtype in TOPICS.items():
            writer.add_topic(topic, msgtype)
        for k, stamp in enumerate(stamps.tolist()):
            q, qd, u = run['q'][k], run['qd'][k], run['u'][k]
            writer.write(JOINT_STATES, stamp, joint_state_cdr(stamp, JOINT_NAMES, [0.0] * 5 + [q], [0.0] * 5 + [qd],
                                                              [0.0] * 5 + [u]))
            writer.write(COMMANDS, stamp, float64_array_cdr([u]))
            writer.write(REFERENCE, stamp, joint_trajectory_cdr(stamp, ['joint_6'], [q], [qd], [u]))
            if (k + 1) % per_chunk == 0:
                writer.flush()
    return path


def raw_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a bag as (topic, log time, CDR bytes), read and decoded by mcap + mcap_ros2 with CRC
    checks (raises on anything unreadable)."""
    found = []
    for mcap_file in bag.glob('*.mcap'):
        with mcap_file.open('rb') as stream:
            reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
            for _, channel, message, _ in reader.iter_decoded_messages(log_time_order=False):
                found.append((channel.topic, message.log_time, bytes(message.data)))
    return found


def damage(bag: Path, target: Path, offsets, rng: np.random.Generator | None = None) -> Path:
    """A copy of `bag` with the bytes at `offsets` of its .mcap changed (to random other values)."""
    shutil.copytree(bag, target)
    (mcap_file,) = target.glob('*.mcap')
    data = bytearray(mcap_file.read_bytes())
    rng = rng or np.random.default_rng(0)
    for offset in offsets:
        data[offset] ^= int(rng.integers(1, 256))
    mcap_file.write_bytes(bytes(data))
    return target


def chunk_offsets(bag: Path) -> list[tuple[int, int]]:
    """(start, end) byte offsets of each chunk record of a bag's .mcap."""
    (mcap_file,) = bag.glob('*.mcap')
    return [(offset, offset + 9 + length) for offset, opcode, length in mcap_records(mcap_file.read_bytes())
            if opcode == 6]


def test_chunks_carry_their_crc(tmp_path) -> None:
    bag = chunked_bag(tmp_path / 'crc', 1000, per_chunk=100)
    (mcap_file,) = bag.glob('*.mcap')
    chunks = [r for r in StreamReader(str(mcap_file), emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) == 10
    assert all(chunk.uncompressed_crc == zlib.crc32(chunk.data) != 0 for chunk in chunks), 'rosbags alone writes 0'
    assert bag_info(bag)['chunks'] == 10 and bag_info(bag)['unchecked_chunks'] == 0


def test_overwritten_bytes_are_detected_and_recover_keeps_only_intact_messages(tmp_path, capsys) -> None:
    # 20 random bytes overwritten. Before: info exit 0, recover exit 0 with an unreadable bag.
    good = chunked_bag(tmp_path / 'good', 3000, per_chunk=250)
    original = set(raw_messages(good))
    size = next(good.glob('*.mcap')).stat().st_size
    chunks = chunk_offsets(good)
    rng = np.random.default_rng(5)
    offsets = rng.integers(0, size, 20)
    bag = damage(good, tmp_path / 'bad', offsets, rng)
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 2 and out == '' and err.count('\n') == 1 and 'corrupt bag' in err, err
    with pytest.raises(BagError, match='unreadable bag') as raised:
        read_joint_run(bag)
    assert '\n' not in str(raised.value)
    code, out, err = run_cli('recover', str(bag), capsys=capsys)
    assert code == 0, err
    recovered = raw_messages(bag.with_name('bad-recovered'))
    assert recovered and set(recovered) <= original, 'every kept message is an original one, byte for byte'
    hit = {k for k, (a, b) in enumerate(chunks) if any(a <= o < b for o in offsets)}
    per_chunk = 3 * 250  # messages in one chunk
    assert 0 < len(hit) < len(chunks)
    assert len(recovered) >= len(original) - per_chunk * len(hit), 'at most the damaged chunks are lost'
    dropped = next(line for line in out.splitlines() if line.startswith('dropped'))
    counted = int(dropped.split()[2])  # 'dropped about N messages'
    assert 0 < counted <= len(original) - len(recovered) and JOINT_STATES in dropped, dropped
    assert f'kept {len(recovered)} of the {len(original)} messages metadata.yaml lists' in out, out
    assert out.count('a chunk that fails its CRC check') >= 1, out


def test_recover_is_suggested_only_when_it_can_help(tmp_path, capsys) -> None:
    good = chunked_bag(tmp_path / 'good', 1000, per_chunk=250)
    every_chunk = [start + 60 for start, _ in chunk_offsets(good)]  # a byte inside each chunk's records
    bag = damage(good, tmp_path / 'hopeless', every_chunk)
    code, _, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 2 and 'cannot rebuild it' in err and 'rebuilds' not in err, err
    with pytest.raises(BagError, match='no intact MCAP chunk is left, so `irb-bag recover` cannot rebuild it'):
        read_joint_run(bag)
    code, out, err = run_cli('recover', str(bag), capsys=capsys)
    assert code == 2 and out == '' and err.count('\n') == 1 and 'nothing intact to recover' in err, err
    assert not bag.with_name('hopeless-recovered').exists()
    one = damage(good, tmp_path / 'one', every_chunk[1:2])
    code, _, err = run_cli('info', str(one), capsys=capsys)
    assert code == 2 and f'`irb-bag recover {one}` rebuilds a bag from the 2250 messages of its intact chunks' in err


def test_undecodable_message_is_refused_and_dropped(tmp_path, capsys) -> None:
    # A chunk whose CRC holds can still hold a message that does not decode (a bad writer): info refuses the
    # bag, recover drops exactly that message and says so.
    states = [joint_state_cdr(k * STEP_NS, JOINT_NAMES, [k] * 6, [0.0] * 6, [0.0] * 6) for k in range(100)]
    broken = bytearray(states[40])
    broken[16:20] = (3_640_655_880).to_bytes(4, 'little')  # a name's string length (the error)
    states[40] = bytes(broken)
    bag = write_bag(tmp_path / 'undecodable', {JOINT_STATES: states})
    code, _, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 2 and 'does not decode as sensor_msgs/msg/JointState' in err and err.count('\n') == 1, err
    recovery = recover_bag(bag)
    assert recovery.kept == {JOINT_STATES: 99} and recovery.dropped == {JOINT_STATES: 1}
    assert any(f'{JOINT_STATES}: 1 messages do not decode' in problem for problem in recovery.problems)
    assert [data for _, _, data in raw_messages(recovery.path)] == states[:40] + states[41:]


@pytest.mark.parametrize(('offset', 'message'), [
    (20, 'the recovered bag does not read back'),  # the names' sequence length: undecodable
    (-8, 'the recovered bag does not hold the messages written to it'),  # the last effort value: decodes
])
def test_recover_never_reports_an_unreadable_output(offset, message, tmp_path, monkeypatch) -> None:
    bag = chunked_bag(tmp_path / 'good', 300, per_chunk=100)
    write = BagWriter.write

    def write_garbage(self, topic: str, log_time_ns: int, data: bytes) -> None:  # a writer bug after the checks
        if topic == JOINT_STATES:
            data = bytearray(data)
            data[offset:offset + 4 if offset + 4 else None] = b'\xff\xff\xff\x7f'
        write(self, topic, log_time_ns, bytes(data))

    monkeypatch.setattr(BagWriter, 'write', write_garbage)
    with pytest.raises(BagError, match=f'{message}.*so nothing was recovered') as raised:
        recover_bag(bag)
    assert '\n' not in str(raised.value) and not (tmp_path / 'good-recovered').exists()


def test_an_index_that_hides_messages_is_detected(tmp_path, capsys) -> None:
    # rosbags reads chunks through the summary's chunk index and skips messages outside its time range: an
    # index entry with a damaged end time would silently hide messages from read_joint_run.
    bag = chunked_bag(tmp_path / 'index', 1000, per_chunk=250)
    (mcap_file,) = bag.glob('*.mcap')
    data = bytearray(mcap_file.read_bytes())
    offset, _, _ = next(r for r in mcap_records(bytes(data)) if r[1] == 8)  # the first chunk index
    start = int.from_bytes(data[offset + 9:offset + 17], 'little')
    data[offset + 17:offset + 25] = (start + 100 * STEP_NS).to_bytes(8, 'little')  # the end time
    mcap_file.write_bytes(bytes(data))
    assert len(read_joint_run(bag)) < 1000, 'what the index hides, rosbags does not read'
    code, _, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 2 and 'its MCAP index disagrees with its data' in err and 'rebuilds' in err, err
    recovery = recover_bag(bag)
    assert recovery.problems == () and len(read_joint_run(recovery.path)) == 1000
    metadata = bag / 'metadata.yaml'
    metadata.write_text(metadata.read_text().replace('message_count: 1000', 'message_count: 999', 1))
    shutil.copy(recovery.path / f'{recovery.path.name}.mcap', mcap_file)
    code, _, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 2 and 'metadata.yaml disagrees with the MCAP data' in err, err


# -- live, over DDS ---------------------------------------------------------------------------------------------
PD_SINE = {'reference.type': 'sine', 'gravity_compensation': True}


def wait_until_recording_both(observer: Observer, recorder, timeout: float = 30.0) -> None:
    """Discovery between processes here sometimes takes a few seconds: wait until the recorder writes both
    the simulator's states and the controller's commands."""
    ok = observer.spin_until(lambda: min(recorder_count(observer, JOINT_STATES),
                                         recorder_count(observer, COMMANDS)) > 0, timeout)
    assert ok, recorder.output()


def test_live_recording_matches_the_simulator(launch, observer, tmp_path, capsys) -> None:
    recorder = launch('recorder_node', {'root': str(tmp_path / 'bags'), 'diagnostics_period': 0.05})
    started = call_trigger(observer, '/recorder_node/start')
    assert started.success, started.message
    bag = Path(started.message.removeprefix('recording to '))
    assert bag.parent == tmp_path / 'bags' and bag.name.startswith('rosbag2_')
    again = call_trigger(observer, '/recorder_node/start')  # one run at a time: the running one is answered
    assert again.success and again.message == f'recording to {bag} (already)', again.message
    log = tmp_path / 'sim.npz'
    sim = launch('sim_node', {'seed': 4, 'noise.position_std': 1e-4, 'noise.velocity_std': 1e-3,
                              'publish_clock': False, 'trajectory_log': str(log)})
    launch('pd_node', PD_SINE)
    wait_until_recording_both(observer, recorder)
    observer.spin_for(2.0)
    stopped = call_trigger(observer, '/recorder_node/stop')
    assert stopped.success and str(bag) in stopped.message, stopped.message
    assert call_trigger(observer, '/recorder_node/stop').message == f'{stopped.message} (already)'
    assert (bag / 'metadata.yaml').is_file() and sorted((tmp_path / 'bags').iterdir()) == [bag]
    assert sim.stop() == 0
    with np.load(log) as data:
        truth = {round(t * RATE): k for k, t in enumerate(data['t'])}
        q, qd, effort = data['q_measured'], data['qd_measured'], data['effort']

    run = read_joint_run(bag)
    steps = np.round(run.t * RATE).astype(int)
    assert len(run) > 1000 and np.all(np.diff(steps) == 1), 'about 2 s of 1 kHz states, none lost'
    rows = [truth[step] for step in steps]
    assert np.array_equal(run.q, q[rows]) and np.array_equal(run.qd, qd[rows]) and np.array_equal(run.u, effort[rows])
    assert run.rate == pytest.approx(RATE)
    counts = assert_readers_agree(bag, run)
    assert_commands_stream_with_the_states(log_times(bag))
    assert f'{COMMANDS} {counts[COMMANDS]}' in stopped.message, 'the recorder wrote every command it counted'
    assert f'{JOINT_STATES} {counts[JOINT_STATES]}' in stopped.message
    code, out, _ = run_cli('info', str(bag), capsys=capsys)
    assert code == 0 and f'{counts[JOINT_STATES]:>9} msgs' in out


@pytest.mark.faults
def test_kill_9_loses_at_most_the_flush_period(launch, observer, tmp_path) -> None:
    root = tmp_path / 'bags'
    recorder = launch('recorder_node', {'root': str(root), 'autostart': True, 'diagnostics_period': 0.05})
    assert recorder.wait_for_output('recording'), recorder.output()
    sim = launch('sim_node', {'publish_clock': False, 'seed': 5, 'noise.position_std': 1e-4})
    launch('pd_node', PD_SINE)
    wait_until_recording_both(observer, recorder)
    assert observer.spin_until(lambda: len(observer.states) > 0, 30.0), sim.output()
    observer.spin_for(1.5)
    seen_stamp = observer.states[-1].stamp_ns
    # It flushes every flush_period: by its latest report, all it had received two periods (+ two 0.05 s ticks)
    # before that report is on disk (the margin: a report may come just before a flush that is due).
    reports = observer.stamped_reports('recorder_node')
    latest_stamp, latest = reports[-1]
    earlier = [values for stamp, values in reports if stamp <= latest_stamp - 2 * (DEFAULT_FLUSH_PERIOD + 0.05)]
    assert earlier and int(latest[f'flushed {JOINT_STATES}']) >= int(earlier[-1][f'messages {JOINT_STATES}']) > 0, \
        (earlier[-1:], latest)
    assert recorder.stop(signal.SIGKILL) == -signal.SIGKILL
    (bag,) = root.iterdir()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='interrupted recording'):
        read_joint_run(bag)
    original = sha256(next(bag.glob('*.mcap')))

    recovered = recover_bag(bag).path
    assert recovered == bag.with_name(bag.name + '-recovered')
    assert sha256(next(bag.glob('*.mcap'))) == original
    run = read_joint_run(recovered)
    stamps = np.round(run.t * NS).astype(np.int64)
    assert np.all(np.diff(stamps) == STEP_NS), 'a gap-free run of 1 ms steps'
    by_stamp = {s.stamp_ns: s.position[5] for s in observer.states}
    common = [k for k, stamp in enumerate(stamps) if stamp in by_stamp]
    assert len(common) > 500
    assert all(run.q[k] == by_stamp[stamps[k]] for k in common), 'recorded values are the published ones'
    # Nothing the recorder had flushed is lost: its diagnostics (every 0.05 s) report how many messages of each
    # topic were on disk at its last flush, and the recovered bag holds at least as many, however fast or slow
    # the messages came. (The flush comes every flush_period of wall time, so that is what a kill can lose.)
    flushed = observer.latest_report('recorder_node')
    lost_seen = seen_stamp / NS - run.t[-1]  # reported: what this process had seen and the bag lacks
    counts = assert_readers_agree(recovered, run)
    for topic in (JOINT_STATES, COMMANDS):
        assert counts[topic] >= int(flushed[f'flushed {topic}']) > 0, (topic, counts, flushed)
    assert_commands_stream_with_the_states(log_times(recovered))
    reference = bag_info(recovered)['topics'][REFERENCE]
    assert (reference['type'], reference['count']) == (TOPICS[REFERENCE], 0), 'topics kept'
    record('bags', 'kill -9 recorder_node at 1 kHz, then irb-bag recover', 1, 'recovered, readers agree',
           f'{lost_seen:.3f} s of /joint_states', 'every flushed message kept (flush_period '
           f'{DEFAULT_FLUSH_PERIOD:g} s)')


def stall(observer: Observer, node, seconds: float) -> float:
    """SIGSTOP a node's process group for `seconds` while this process keeps spinning; the stall's length [s]."""
    os.killpg(node.process.pid, signal.SIGSTOP)
    started = time.monotonic()
    try:
        observer.spin_for(seconds)
    finally:
        os.killpg(node.process.pid, signal.SIGCONT)
    return time.monotonic() - started


def stalled_recording(launch, observer: Observer, tmp_path: Path, seconds: float):
    """Record sim_node at 1 kHz, stall the recorder for `seconds` after 1 s, let it catch up for 1.5 s, stop:
    the ~/stop reply, the bag, the stall's length [s], the recorder's last diagnostics before the stop, it, and
    the newest stamps [ns] this process had heard as the stall began and ended."""
    recorder = launch('recorder_node', {'root': str(tmp_path / 'bags'), 'diagnostics_period': 0.05})
    started = call_trigger(observer, '/recorder_node/start')
    assert started.success, started.message
    launch('sim_node', {'publish_clock': False, 'seed': 7})
    assert observer.spin_until(lambda: recorder_count(observer) > 0, 30.0), recorder.output()
    assert observer.spin_until(lambda: observer.states, 30.0)
    observer.spin_for(1.0)
    before = observer.states[-1].stamp_ns
    stalled = stall(observer, recorder, seconds)
    resumed = observer.states[-1].stamp_ns
    observer.spin_for(1.5)
    status = [d for d in observer.diagnostics if d.name.startswith('recorder_node')][-1]
    stopped = observer.call(Trigger, '/recorder_node/stop', Trigger.Request(), 60.0)
    # (unanswered once in about seven clean-clone runs, never reproduced since: whether the request reached the
    # recorder, which logs every stop, is then in its output)
    assert stopped is not None, f'~/stop unanswered 60 s after the stall; recorder_node: {recorder.output()[-2000:]}'
    assert stopped.success, stopped.message
    return stopped, Path(started.message.removeprefix('recording to ')), stalled, status, recorder, (before, resumed)


@pytest.mark.faults
def test_a_stall_within_the_bound_loses_nothing(launch, observer, tmp_path) -> None:
    # sim_node's publisher keeps PUBLISHER_DEPTH states (1.0 s at 1 kHz) for a reader that does not acknowledge,
    # until the recorder asks for them again (RESEND_DELAY after it resumes); the recorder's subscription holds
    # that backlog plus 1 s of new states while it catches up.
    assert STALL_BOUND + RESEND_DELAY <= PUBLISHER_DEPTH / RATE and DEFAULT_QUEUE_DEPTH >= PUBLISHER_DEPTH + RATE
    seconds = 2 * STALL_BOUND / 3
    stopped, bag, stalled, status, _, (before, resumed) = stalled_recording(launch, observer, tmp_path, seconds)
    assert stalled >= seconds and 'no gaps in the header stamps' in stopped.message, stopped.message
    run = read_joint_run(bag)
    assert run.gaps == () and np.all(np.diff(np.round(run.t * RATE).astype(int)) == 1), 'every state recorded'
    assert round(run.t[0] * NS) <= before and round(run.t[-1] * NS) >= resumed, 'the run spans the stall'
    values = {kv.key: kv.value for kv in status.values}
    assert values[f'gaps {JOINT_STATES}'] == '0' and values[f'missing {JOINT_STATES}'] == '0', values
    # No gap warning; (a WARN for one silent 0.05 s diagnostics period can come from a VM pause of this machine)
    assert status.level == OK or 'gaps' not in status.message, status.message
    record('bags', f'SIGSTOP recorder_node {stalled:.2f} s at 1 kHz (within the {STALL_BOUND:g} s bound)', 1,
           'every state recorded, no gap', '0 messages', '0')


@pytest.mark.faults
def test_a_longer_stall_is_reported_as_a_gap_of_the_right_size(launch, observer, tmp_path, capsys) -> None:
    # A 2 s SIGSTOP lost about 1 s of states without a word. How much a stall loses depends on
    # what the middleware buffers for the stopped reader besides the publisher's PUBLISHER_DEPTH (Fast DDS's
    # shared-memory segment held a whole 2 s stall once in CI), so the stall is 5 s: 5000 states against at
    # most a few thousand buffered, certainly a loss, and every lost state must be reported.
    stopped, bag, stalled, status, recorder, _ = stalled_recording(launch, observer, tmp_path, 5.0)
    run = read_joint_run(bag)
    steps = np.diff(np.round(run.t * RATE).astype(int))
    lost = int(np.sum(steps - 1))  # the states missing from the bag
    largest = max(run.gaps, key=lambda gap: gap.duration)
    # The gaps are the holes, each with the right size, the largest within the stall (small ones can open as the
    # stall begins and, on a loaded machine, while the recorder works through its backlog: 4 gaps seen with a
    # CPU hog on one core).
    assert [gap.missing for gap in run.gaps] == (steps[steps > 1] - 1).tolist() and run.gaps
    assert largest.duration <= stalled + RESEND_DELAY, (largest, stalled)
    # Of the stall x RATE states published meanwhile, the publisher kept the last PUBLISHER_DEPTH for the
    # recorder, until it asks again a resend round trip after SIGCONT; Fast DDS's shared-memory transport may
    # have queued more.
    high = (stalled + RESEND_DELAY) * RATE - PUBLISHER_DEPTH
    assert 1 <= lost <= high, (stalled, lost, high)
    assert (f'gaps in the header stamps: {JOINT_STATES} {len(run.gaps)} (about {lost} messages lost, the largest '
            f'{largest.duration:.3f} s)') in stopped.message, stopped.message
    assert status.level == WARN and 'gaps in the header stamps' in status.message
    # the diagnostics after the stop report the run's gaps (idle: the last run's), as the bag has them
    assert observer.spin_until(lambda: observer.latest_report('recorder_node').get('state') == 'idle', 10.0)
    values = observer.latest_report('recorder_node')
    assert (values[f'gaps {JOINT_STATES}'], values[f'missing {JOINT_STATES}'],
            values[f'largest gap {JOINT_STATES}']) == (str(len(run.gaps)), str(lost), f'{largest.duration:.3f} s')
    log = next(line for line in recorder.output().splitlines() if 'gap in the header stamps' in line)
    assert '[WARN]' in log and f'about {run.gaps[0].missing} messages lost' in log, log
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 0 and f'in the header stamps, about {lost} messages missing' in out, err
    record('bags', f'SIGSTOP recorder_node {stalled:.2f} s at 1 kHz', 1,
           'gaps reported in log, diagnostics WARN, ~/stop, irb-bag info', f'{lost} messages, all reported',
           f'1..{high:.0f}, every one reported')
