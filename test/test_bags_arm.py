"""Arm bags: n joints' /joint_states written with write_arm_bag and read back with read_arm_run (irb_bags):
exact round trips, messages of other shapes, runs, read_joint_run as the one-joint view, one-line errors, speed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from irb_bags import (
    JOINT_STATES,
    TOPICS,
    BagError,
    BagWriter,
    bag_info,
    joint_state_cdr,
    read_arm_run,
    read_joint_run,
    write_arm_bag,
)

NS = 1_000_000_000
NAMES = tuple(f'joint_{k}' for k in range(1, 7))


def arm_samples(n: int, joints: int = 6, rate: float = 5000.0, seed: int = 0) -> dict:
    """n samples of `joints` joints at `rate`: random values, every one different from every other."""
    rng = np.random.default_rng(seed)
    q, qd, effort = rng.normal(size=(3, n, joints)) * np.array([1.0, 5.0, 50.0])[:, None, None]
    return {'t': np.arange(n) / rate, 'q': q, 'qd': qd, 'effort': effort}


def decoded_by_mcap(bag: Path) -> list:
    """Every /joint_states message, decoded by the mcap library's own ROS 2 decoder."""
    (mcap_file,) = bag.glob('*.mcap')
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [msg for _, channel, _, msg in reader.iter_decoded_messages() if channel.topic == JOINT_STATES]


def write_states(path: Path, messages: list[bytes], step_ns: int = 1_000_000) -> Path:
    with BagWriter(path) as writer:
        writer.add_topic(JOINT_STATES, TOPICS[JOINT_STATES])
        for k, data in enumerate(messages):
            writer.write(JOINT_STATES, k * step_ns, data)
    return path


def test_round_trip_is_exact(tmp_path) -> None:
    data = arm_samples(1000)
    bag = write_arm_bag(tmp_path / 'arm', **data, joint_names=NAMES)
    run = read_arm_run(bag)
    assert run.joints == NAMES and len(run) == 1000 and run.q.shape == run.qd.shape == run.effort.shape == (1000, 6)
    for name in ('q', 'qd', 'effort'):
        assert np.array_equal(getattr(run, name), data[name]), name
    # t becomes whole nanoseconds: at 5 kHz sample k is k * 200000 ns exactly.
    assert np.array_equal(np.round(run.t * NS).astype(np.int64), np.arange(1000) * 200_000)
    assert run.rate == pytest.approx(5000.0, rel=1e-12) and run.gaps == () and run.warnings == ()
    assert run.repeated_stamps == 0 and len(run.runs) == 1
    assert not run.q.flags.writeable
    # An independent reader sees the same: /joint_states only, names, values, stamps.
    messages = decoded_by_mcap(bag)
    assert set(bag_info(bag)['topics']) == {JOINT_STATES} and len(messages) == 1000
    assert tuple(messages[7].name) == NAMES and np.array_equal(messages[7].effort, data['effort'][7])
    assert messages[999].header.stamp.sec * NS + messages[999].header.stamp.nanosec == 999 * 200_000


def test_joints_are_read_in_the_order_asked(tmp_path) -> None:
    data = arm_samples(50, seed=1)
    bag = write_arm_bag(tmp_path / 'arm', **data, joint_names=NAMES)
    run = read_arm_run(bag, joints=['joint_6', 'joint_2'])
    assert run.joints == ('joint_6', 'joint_2')
    assert np.array_equal(run.q, data['q'][:, [5, 1]]) and np.array_equal(run.effort, data['effort'][:, [5, 1]])
    # read_joint_run is the one-joint view of the same reader.
    one = read_joint_run(bag, 'joint_4')
    assert np.array_equal(one.q, data['q'][:, 3]) and np.array_equal(one.qd, data['qd'][:, 3])
    assert np.array_equal(one.u, data['effort'][:, 3]) and np.array_equal(one.t, run.t) and one.joint == 'joint_4'


def test_any_number_of_joints(tmp_path) -> None:
    data = arm_samples(20, joints=3, rate=1000.0, seed=2)
    bag = write_arm_bag(tmp_path / 'three', **data, joint_names=('a', 'b', 'c'))
    run = read_arm_run(bag)
    assert run.joints == ('a', 'b', 'c') and np.array_equal(run.qd, data['qd'])
    assert run.rate == pytest.approx(1000.0, rel=1e-12)


def test_without_velocities(tmp_path) -> None:
    data = arm_samples(30, seed=3)
    bag = write_arm_bag(tmp_path / 'noqd', data['t'], data['q'], None, data['effort'], NAMES)
    assert all(len(msg.velocity) == 0 for msg in decoded_by_mcap(bag))  # empty, not zeros
    with pytest.raises(BagError, match=r'has no velocity for joint_1, .*joint_6 \(require_velocity=False') as raised:
        read_arm_run(bag)
    assert '\n' not in str(raised.value)
    run = read_arm_run(bag, require_velocity=False)
    assert run.qd is None and np.array_equal(run.q, data['q']) and np.array_equal(run.effort, data['effort'])
    with pytest.raises(BagError, match='has no velocity for joint_6'):
        read_joint_run(bag)


def test_messages_of_other_shapes_are_matched_by_name(tmp_path) -> None:
    # Every third message after the first lists the joints in reverse order, one carries a frame id: decoded one
    # by one. The first message's order is the default order of the columns.
    messages = []
    for k in range(12):
        order = NAMES[::-1] if k % 3 == 1 else NAMES
        position = [10.0 * k + NAMES.index(name) for name in order]
        messages.append(joint_state_cdr(k * 1_000_000, order, position, np.multiply(position, 2),
                                        np.multiply(position, 3), frame_id='world' if k == 7 else ''))
    run = read_arm_run(write_states(tmp_path / 'mixed', messages))
    expected = 10.0 * np.arange(12)[:, None] + np.arange(6)
    assert np.array_equal(run.q, expected) and np.array_equal(run.qd, 2 * expected)
    assert np.array_equal(run.effort, 3 * expected)
    messages[0] = joint_state_cdr(0, NAMES[::-1], np.arange(6.0)[::-1], np.zeros(6), np.zeros(6))
    reversed_first = read_arm_run(write_states(tmp_path / 'reversed', messages))
    assert reversed_first.joints == NAMES[::-1] and np.array_equal(reversed_first.q, expected[:, ::-1])


def test_repeated_stamps_and_runs(tmp_path) -> None:
    # Two runs, each repeating t = 0 three times (the lockstep hand-shake): the longer is read.
    messages = []
    for run_index, length in enumerate((40, 60)):
        for k in [0, 0, 0, *range(length)]:
            value = 1000.0 * run_index + k
            messages.append(joint_state_cdr(k * 1_000_000, NAMES[:2], [value, -value], [0.0, 0.0], [1.0, 2.0]))
    bag = write_states(tmp_path / 'two', messages)
    run = read_arm_run(bag)
    assert run.run == 1 and len(run) == 60 and run.repeated_stamps == 6 and len(run.runs) == 2
    assert np.array_equal(run.q[:, 1], -(1000.0 + np.arange(60))) and 'holds 2 runs' in run.warnings[0]
    assert len(read_arm_run(bag, run=0)) == 40


def bad_bag(kind: str, root: Path) -> Path:
    """A /joint_states bag read_arm_run must refuse (five messages of joint_1..joint_6 unless said)."""
    position, velocity, effort = [0.5] * 6, [0.1] * 6, [2.0] * 6
    shapes = {'missing-joint': (NAMES[:5], position[:5], velocity[:5], effort[:5]),
              'empty-effort': (NAMES, position, velocity, []),
              'short-velocity': (NAMES, position, velocity[:4], effort)}
    if kind in shapes:
        return write_states(root / kind, [joint_state_cdr(k * 1_000_000, *shapes[kind]) for k in range(5)])
    if kind == 'nan':
        rows = [(position, velocity, effort)] * 5
        rows[3] = (position, velocity, [2.0, 2.0, float('nan'), 2.0, 2.0, 2.0])
        return write_states(root / kind, [joint_state_cdr(k * 1_000_000, NAMES, *row) for k, row in enumerate(rows)])
    if kind == 'one-sample':
        return write_states(root / kind, [joint_state_cdr(0, NAMES, position, velocity, effort)])
    if kind == 'one-stamp':  # two messages, one stamp: one distinct sample
        return write_states(root / kind, [joint_state_cdr(0, NAMES, position, velocity, effort)] * 2, step_ns=0)
    raise ValueError(kind)


@pytest.mark.parametrize(('kind', 'joints', 'message'), [
    ('missing-joint', None, r'joint joint_6 is not in /joint_states \(joints: joint_1, joint_2, joint_3, joint_4, '
                            r'joint_5\)'),
    ('missing-joint', ['joint_1', 'joint_6', 'joint_7'], r'joints joint_6, joint_7 are not in /joint_states'),
    ('empty-effort', None, r'/joint_states has no effort for joint_1, joint_2, .*joint_6$'),
    ('short-velocity', ['joint_1', 'joint_5', 'joint_6'], r'/joint_states has no velocity for joint_5, joint_6$'),
    ('nan', None, r'/joint_states sample 3 \(t = 0.003000 s\) has a non-finite effort of joint_3 \(1 such samples\)'),
    ('one-sample', None, r'1 messages on /joint_states, a run needs at least 2'),
    ('one-stamp', None, r'run 0 of /joint_states has 1 distinct stamp\(s\), a run needs at least 2'),
])
def test_bad_bags_give_one_line_errors(kind, joints, message, tmp_path) -> None:
    if kind == 'missing-joint' and joints is None:
        joints = NAMES
    with pytest.raises(BagError, match=message) as raised:
        read_arm_run(bad_bag(kind, tmp_path), joints=joints)
    assert '\n' not in str(raised.value) and str(raised.value).startswith(str(tmp_path / kind))


def test_the_other_joints_of_a_nan_row_still_read(tmp_path) -> None:
    # Only the joints read are checked: joint_3's NaN effort does not stop reading joint_1 and joint_2.
    run = read_arm_run(bad_bag('nan', tmp_path), joints=['joint_1', 'joint_2'])
    assert np.array_equal(run.effort, np.full((5, 2), 2.0))


@pytest.mark.parametrize(('change', 'message'), [
    ({'t': np.array([0.0, 0.1, 0.1, 0.3])}, r't must increase \(by 1 ns at least\): t\[2\] = 0.1 s follows t\[1\]'),
    ({'t': np.array([0.0, 0.1, np.nan, 0.3])}, 't must be finite and >= 0 s'),
    ({'t': np.array([-0.1, 0.1, 0.2, 0.3])}, 't must be finite and >= 0 s'),
    ({'t': np.array([0.0])}, 'a run needs at least 2 samples, got 1'),
    ({'q': np.zeros((4, 5))}, r'q must have shape \(4, 6\) \(samples x joints\), got \(4, 5\)'),
    ({'qd': np.full((4, 6), np.inf)}, r'qd\[0, 0\] is inf: every value must be finite'),
    ({'effort': np.where(np.arange(24).reshape(4, 6) == 13, np.nan, 0.0)}, r'effort\[2, 1\] is nan'),
    ({'joint_names': NAMES[:5] + ('joint_1',)}, 'joint_names must be distinct'),
])
def test_write_refuses_bad_input(change, message, tmp_path) -> None:
    arguments = {'t': np.arange(4) * 0.1, 'q': np.zeros((4, 6)), 'qd': np.zeros((4, 6)),
                 'effort': np.zeros((4, 6)), 'joint_names': NAMES, **change}
    with pytest.raises(BagError, match=message):
        write_arm_bag(tmp_path / 'bad', **arguments)
    assert not (tmp_path / 'bad').exists()


def test_45000_samples_of_six_joints_read_back(tmp_path) -> None:
    """The size of the real TX40 run: every value back (its speed is `make bench`'s, section 7)."""
    data = arm_samples(45_000, seed=4)
    bag = write_arm_bag(tmp_path / 'big', **data, joint_names=NAMES)
    run = read_arm_run(bag)
    assert np.array_equal(run.effort, data['effort']) and len(run) == 45_000
    assert np.array_equal(run.q, data['q']) and np.array_equal(run.qd, data['qd'])
