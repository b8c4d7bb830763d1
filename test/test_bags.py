"""Run bags: offline and live bags read back identically by our reader and two independent ones; kill -9 and
truncation recovery; damaged bags give one-line errors (irb_ident.bags, recorder_node, irb-bag)."""

from __future__ import annotations

import hashlib
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from std_srvs.srv import Trigger

from irb_common.observer import Observer
from irb_common.processes import find_executable
from irb_ident import bag_cli
from irb_ident.bags import (
    COMMANDS,
    DEFAULT_FLUSH_PERIOD,
    JOINT_STATES,
    REFERENCE,
    TOPICS,
    TYPESTORE,
    BagError,
    BagWriter,
    bag_info,
    float64_array_cdr,
    joint_state_cdr,
    latest_bag,
    read_joint_run,
    recover_bag,
    write_run_bag,
)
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


def assert_readers_agree(bag: Path) -> Counter:
    """rosbags AnyReader, mcap + mcap_ros2, bag_info and read_joint_run see the same messages."""
    by_rosbags = counts_by_rosbags(bag)
    by_mcap, stamps, positions = read_with_mcap(bag)
    assert by_rosbags == by_mcap
    assert {topic: entry['count'] for topic, entry in bag_info(bag)['topics'].items() if entry['count']} == by_mcap
    run = read_joint_run(bag)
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


def call_trigger(observer: Observer, service: str, timeout: float = 20.0) -> Trigger.Response:
    client = observer.node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=timeout), f'no service {service}'
    future = client.call_async(Trigger.Request())
    assert observer.spin_until(future.done, timeout), f'{service} did not answer'
    observer.node.destroy_client(client)
    return future.result()


def recorder_count(observer: Observer, topic: str = JOINT_STATES) -> int:
    """Messages on `topic` in the recorder's latest diagnostics (-1 before any)."""
    mine = [d for d in observer.diagnostics if d.name.startswith('recorder_node')]
    return int({kv.key: kv.value for kv in mine[-1].values}[f'messages {topic}']) if mine else -1


@pytest.fixture
def observer(ros_context):
    obs = Observer(ros_context)
    yield obs
    obs.close()


# -- offline ----------------------------------------------------------------------------------------------------
def test_bags_module_is_ros_free() -> None:
    code = 'import sys, irb_ident.bags, irb_ident.bag_cli; sys.exit("rclpy" in sys.modules)'
    assert subprocess.run([sys.executable, '-c', code], timeout=60).returncode == 0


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


def test_damaged_record_length_ends_the_recovery(tmp_path) -> None:
    run = synthetic_run(12_000, seed=6)
    bag = write_run_bag(tmp_path / 'run', **run)
    mcap_file = next(bag.glob('*.mcap'))
    data = bytearray(mcap_file.read_bytes())
    # Walk the records (opcode, uint64 length, body) after the 8-byte magic to the second chunk (opcode 6).
    offset, chunks = 8, 0
    while chunks < 2:
        opcode, length = data[offset], int.from_bytes(data[offset + 1:offset + 9], 'little')
        chunks += opcode == 6
        if chunks < 2:
            offset += 9 + length
    data[offset + 1:offset + 9] = (2**45).to_bytes(8, 'little')  # a length no file holds
    mcap_file.write_bytes(bytes(data))
    (bag / 'metadata.yaml').unlink()
    back = read_joint_run(recover_bag(bag))
    assert 0 < len(back) < len(run['t']) and np.array_equal(back.q, run['q'][:len(back)])


def test_latest_bag_is_the_last_completed_one(tmp_path) -> None:
    with pytest.raises(BagError, match='no complete bag'):
        latest_bag(tmp_path)
    run = synthetic_run(10)
    first = write_run_bag(tmp_path / 'b-first', **run)
    second = write_run_bag(tmp_path / 'a-second', **run)
    (tmp_path / 'c-open').mkdir()  # a recording in progress has no metadata.yaml yet
    assert latest_bag(tmp_path) == second and first != second


def test_offline_speed_100k_samples(tmp_path) -> None:
    run = synthetic_run(100_000)
    start = time.perf_counter()
    bag = write_run_bag(tmp_path / 'long', run['t'], run['q'], run['qd'], run['u'],
                        reference=(run['q'], run['qd'], run['u']))
    written = time.perf_counter()
    back = read_joint_run(bag)
    done = time.perf_counter()
    assert np.array_equal(back.u, run['u'])
    # Typically 1.3 s and 0.5 s on the 2-core machine; generous limits for a loaded one.
    assert written - start < 8.0 and done - written < 4.0, (written - start, done - written)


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
        counts = assert_readers_agree(recovered)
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
    elif kind == 'two-runs':
        write_bag(bag, {JOINT_STATES: [joint_state_cdr(k % 3 * STEP_NS, JOINT_NAMES, [0.0] * 6, [0.0] * 6, [0.0] * 6)
                                       for k in range(6)]})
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
    ('two-runs', r'stamps go backwards at sample 3 \(0.002000 s -> 0.000000 s\)', False),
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


def test_cli_in_a_process_errors_without_traceback(tmp_path) -> None:
    bag = damaged_bag('corrupt', tmp_path)
    result = subprocess.run([find_executable('irb-bag'), 'info', str(bag)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and result.stdout == ''
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr, result.stderr
    usage = subprocess.run([find_executable('irb-bag'), 'frobnicate'], capture_output=True, text=True, timeout=60)
    assert usage.returncode == 2 and usage.stderr.count('\n') == 1


def test_info_lists_topics_types_and_counts(tmp_path, capsys) -> None:
    run = synthetic_run(2001)
    bag = write_run_bag(tmp_path / 'run', **run, reference=(run['q'], run['qd'], run['u']))
    code, out, err = run_cli('info', str(bag), capsys=capsys)
    assert code == 0, err
    for topic, msgtype in TOPICS.items():
        line = next(line for line in out.splitlines() if line.strip().startswith(topic))
        assert msgtype in line and ' 2001 msgs' in line and '1000.0 Hz' in line
    assert 'duration:  2.000 s' in out and 'messages:  6003' in out and 'mcap (rosbag2 version 9)' in out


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
    assert not call_trigger(observer, '/recorder_node/start').success, 'one run at a time'
    log = tmp_path / 'sim.npz'
    sim = launch('sim_node', {'seed': 4, 'noise.position_std': 1e-4, 'noise.velocity_std': 1e-3,
                              'publish_clock': False, 'trajectory_log': str(log)})
    launch('pd_node', PD_SINE)
    wait_until_recording_both(observer, recorder)
    observer.spin_for(2.0)
    stopped = call_trigger(observer, '/recorder_node/stop')
    assert stopped.success and str(bag) in stopped.message, stopped.message
    assert (bag / 'metadata.yaml').is_file()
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
    counts = assert_readers_agree(bag)
    # Once both streams reach the recorder, commands are logged continuously. Not one per state: in real time
    # pd_node's depth-10 queues lose some states in the simulator's catch-up bursts, and a recorder that lags
    # more than 10 commands behind loses commands in pd_node's depth-10 publisher history (about 2 % here).
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        logged = [(c.topic, t) for c, t, _ in reader.messages()]
    both_from = max(min(t for topic, t in logged if topic == name) for name in (JOINT_STATES, COMMANDS))
    window = Counter(topic for topic, t in logged if t >= both_from)
    assert window[COMMANDS] > 0.75 * window[JOINT_STATES], window
    assert f'{JOINT_STATES} {counts[JOINT_STATES]}' in stopped.message
    code, out, _ = run_cli('info', str(bag), capsys=capsys)
    assert code == 0 and f'{counts[JOINT_STATES]:>9} msgs' in out


def test_kill_9_loses_at_most_the_flush_period(launch, observer, tmp_path) -> None:
    root = tmp_path / 'bags'
    recorder = launch('recorder_node', {'root': str(root), 'autostart': True, 'diagnostics_period': 0.05})
    assert recorder.wait_for_output('recording'), recorder.output()
    sim = launch('sim_node', {'publish_clock': False, 'seed': 5, 'noise.position_std': 1e-4})
    launch('pd_node', PD_SINE)
    wait_until_recording_both(observer, recorder)
    assert observer.spin_until(lambda: len(observer.states) > 0, 30.0), sim.output()
    observer.spin_for(1.5)
    seen_stamp, received = observer.states[-1].stamp_ns, recorder_count(observer)
    assert recorder.stop(signal.SIGKILL) == -signal.SIGKILL
    (bag,) = root.iterdir()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='interrupted recording'):
        read_joint_run(bag)
    original = sha256(next(bag.glob('*.mcap')))

    recovered = recover_bag(bag)
    assert recovered == bag.with_name(bag.name + '-recovered')
    assert sha256(next(bag.glob('*.mcap'))) == original
    run = read_joint_run(recovered)
    stamps = np.round(run.t * NS).astype(np.int64)
    assert np.all(np.diff(stamps) == STEP_NS), 'a gap-free run of 1 ms steps'
    by_stamp = {s.stamp_ns: s.position[5] for s in observer.states}
    common = [k for k, stamp in enumerate(stamps) if stamp in by_stamp]
    assert len(common) > 500
    assert all(run.q[k] == by_stamp[stamps[k]] for k in common), 'recorded values are the published ones'
    # The bound: what the recorder had received at the kill, less what survived, is at most one flush
    # period (+ one 0.05 s housekeeping tick). Against what this process had seen, the recorder's own delivery
    # lag adds to it (measured 0.005-0.245 s in total).
    lost_received = (received - len(run) - run.repeated_stamps) / RATE
    lost_seen = seen_stamp / NS - run.t[-1]
    assert lost_received <= DEFAULT_FLUSH_PERIOD + 0.05, (lost_received, lost_seen)
    assert lost_seen <= DEFAULT_FLUSH_PERIOD + 0.3, (lost_received, lost_seen)
    counts = assert_readers_agree(recovered)
    # Both streams were confirmed flowing, then 1.5 s passed before the kill, of which at most the flush period
    # (+ a tick) is lost: at least 1.2 s of 1 kHz commands survive (10 % allowance for delivery under load).
    assert counts[COMMANDS] >= 0.9 * (1.5 - DEFAULT_FLUSH_PERIOD - 0.05) * RATE, counts
    assert bag_info(recovered)['topics'][REFERENCE] == {'type': TOPICS[REFERENCE], 'count': 0}, 'topics kept'
