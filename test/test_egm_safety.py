"""The EGM driver's safety against what networks and controllers actually send, ROS-free: only the configured
controller's source is heard, a restart begins a new session at the feedback and zero speed, one datagram never
breaks the speed ramp, truncated and out-of-range messages are never states, a step is travelled within the speed
limit, trajectories are checked whole (implied speed, horizon, size), stamps never go back, and the answer time
counts the wait in the socket's queue."""

from __future__ import annotations

import math
import socket
import time

import fault_table
import numpy as np
import pytest

from irb_common.hardware import JointLimits
from irb_common.trajectory import ReceivedTrajectory, TrajectoryChecks, trajectory_message
from irb_driver.egm import DEGREE, encode_robot, encode_sensor, parse_robot
from irb_driver.fake_controller import FakeController, ServoOptions
from irb_driver.link import ControllerClock, EgmLink, enable_receive_timestamps, receive
from irb_driver.session import NOMINAL_CYCLE, EgmSession, SessionLimits

N = 6
LOWER, UPPER, VELOCITY = np.full(N, -2.0), np.full(N, 2.0), np.full(N, 1.0)
LIMITS = SessionLimits(LOWER, UPPER, VELOCITY, speed_step=0.05, reference_timeout=0.1)
START = np.array([0.1, 0.2, 0.3, 0.0, 0.5, -1.0])
CONTROLLER = ('127.0.0.1', 40001)
INTRUDER = ('127.0.0.1', 40002)
DT = NOMINAL_CYCLE


def _datagram(positions, seqno: int, t: float, **states) -> bytes:
    return encode_robot(seqno, t, positions, feedback_time=t, **states)


class Loop:
    """A session behind its link, fed one controller message per cycle; records every answer."""

    def __init__(self, limits: SessionLimits = LIMITS, controller_port: int = 0) -> None:
        self.session = EgmSession(limits)
        self.link = EgmLink(self.session, '127.0.0.1', controller_port)
        self.answers: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.seqno, self.t = 0, 10.0  # s, the controller clock

    def send(self, data: bytes, source=CONTROLLER, now: float | None = None):
        frame = self.link.accept(data, source, self.t if now is None else now)
        if frame is None:
            return None
        answer = self.session.answer(frame, self.t if now is None else now)
        if answer is not None:
            self.answers.append((self.t, *answer))
        return answer

    def cycle(self, positions, **states):
        self.seqno, self.t = self.seqno + 1, self.t + DT
        return self.send(_datagram(positions, self.seqno, self.t, **states))


@pytest.mark.faults
def test_only_the_controllers_source_is_heard() -> None:
    """Another sender on the same host (another port) or another address is never answered and never changes the
    session: its 'motors off' then 'ready 0.5 rad away', 1e6 degrees, or a seqno kept 2 ahead of the controller's.
    Once the controller has been silent for new_session_gap another port may take over, as a new session starting
    at its own feedback at zero speed; with controller_port set, never."""
    loop = Loop()
    for _ in range(5):
        assert loop.cycle(START) is not None
    before = (loop.session.positions.copy(), loop.session.stats.received)
    intruder = [_datagram(START, loop.seqno + 1, loop.t, motors='off'),
                _datagram(START + [0, 0.5, 0, 0, 0, 0], loop.seqno + 2, loop.t),
                _datagram(np.full(N, 1e6 * DEGREE), loop.seqno + 3, loop.t)]
    for data in intruder:
        assert loop.send(data, INTRUDER) is None
        assert loop.send(data, ('10.0.0.7', CONTROLLER[1])) is None
    assert np.array_equal(loop.session.positions, before[0]) and loop.session.stats.received == before[1]
    answered = 0
    for _ in range(100):  # the intruder keeps its seqno 2 ahead of the controller's: the controller is answered
        assert loop.send(_datagram(START + 0.3, loop.seqno + 2, loop.t), INTRUDER) is None
        answered += loop.cycle(START) is not None
    assert answered == 100 and loop.session.stats.lost == 0 and loop.session.stats.resets == 0
    assert loop.link.stats.foreign == 6 + 100 and loop.link.stats.last_foreign == '127.0.0.1:40002'
    assert np.abs(loop.answers[-1][1] - START).max() == 0.0
    # the controller silent for longer than new_session_gap: another port takes over, as a new session
    loop.t += LIMITS.new_session_gap + DT
    moved = START + [0, 0.5, 0, 0, 0, 0]
    assert loop.send(_datagram(moved, 1, loop.t), INTRUDER) is None  # a new session waits for a second message
    loop.t += DT
    first = loop.send(_datagram(moved, 2, loop.t), INTRUDER)
    assert first is not None and np.array_equal(first[0], moved) and not np.any(first[1])
    assert loop.session.stats.sessions == 2 and 'new source' in loop.session.stats.last_end
    pinned = Loop(controller_port=CONTROLLER[1])  # controller_port set: no one else, silent or not
    pinned.cycle(START)
    pinned.t += 10.0
    assert pinned.send(_datagram(moved, 1, pinned.t), INTRUDER) is None and pinned.link.stats.foreign == 1
    fault_table.record('egm', 'a second sender on the EGM port: motors off, ready 0.5 rad away, 1e6 deg, seqno 2 '
                       'ahead (100 cycles), another address', 106, 'never answered or read; the controller answered '
                       'every cycle (100 of 100)', '0 answers', 'foreign = 106; position reference unchanged')


RESTARTS = {
    'seqno reset': lambda loop: 0,
    'pause 0.2 s': lambda loop: (setattr(loop, 't', loop.t + 0.2), loop.seqno + 1)[1],
    'pause 3 s': lambda loop: (setattr(loop, 't', loop.t + 3.0), loop.seqno + 1)[1],
    'clock back 0.5 s': lambda loop: (setattr(loop, 't', loop.t - 0.5), loop.seqno + 1)[1],
}


@pytest.mark.faults
@pytest.mark.parametrize('restart', [*RESTARTS, 'EGM restarted', 'feedback jump'])
def test_a_restart_begins_a_new_session_at_the_feedback(restart: str) -> None:
    """A controller restarted at another pose (joint_2 0.2 -> 0.5 rad) is answered with that pose at zero speed,
    and held there: the old session's reference (fresh, toward 0.2) is never sent again."""
    loop = Loop()
    for _ in range(3):
        loop.cycle(START)
    target = START + [0.0, 0.1, 0.0, 0.0, 0.0, 0.0]
    for _ in range(20):  # following a streamed reference
        assert loop.session.set_reference(target, None, loop.t) == ''
        loop.cycle(START + [0.0, 0.001 * loop.seqno, 0, 0, 0, 0])
    assert loop.answers[-1][2][1] > 0  # moving toward it
    moved = START + [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    assert loop.session.set_reference(target, None, loop.t) == ''  # still fresh when the restart comes
    if restart in RESTARTS:
        seqno = RESTARTS[restart](loop)
        loop.seqno, loop.t = seqno, loop.t + DT
        unconfirmed = loop.send(_datagram(moved, seqno, loop.t))
    elif restart == 'EGM restarted':
        assert loop.cycle(moved, mci='stopped') is None
        unconfirmed = loop.cycle(moved)
    else:  # the same seqno stream and clock, the feedback 0.3 rad away in one cycle (another robot, a restart)
        unconfirmed = loop.cycle(moved)
    assert unconfirmed is None  # after a session, a new one begins on two messages in a row that agree
    first = loop.cycle(moved)
    assert first is not None and np.array_equal(first[0], moved) and not np.any(first[1]), first
    assert loop.session.stats.ended == 1 and loop.session.stats.last_end, loop.session.stats
    for _ in range(10):  # no new reference: held where the restarted robot is
        positions, speeds = loop.cycle(moved)
        assert np.array_equal(positions, moved) and not np.any(speeds)
    fault_table.record('egm', f'controller restart at another pose (joint_2 +0.3 rad): {restart}', 1,
                       f'new session ({loop.session.stats.last_end}); first answer the new feedback at 0 rad/s, '
                       'held', '-', 'old reference never sent; 0 rad/s')


@pytest.mark.faults
def test_one_datagram_never_breaks_the_ramp() -> None:
    """Moving at 1 rad/s, one 'motors off' message (EGM still running), or up to silence_cycles of them, is not
    answered and the speed reference carries on: between the answers before and after it changes by at most
    speed_step per cycle elapsed; a second spell within new_session_gap ends the session. Every truncation of a
    datagram is unusable or the whole message; none moves the session."""
    limits = SessionLimits(LOWER, UPPER, np.full(N, 1.2), speed_step=0.05, reference_timeout=0.1)
    loop = Loop(limits)
    loop.cycle(START)
    q = START.copy()
    for _ in range(300):  # a point moving at 1 rad/s on joint_1 (caught up with after the ramp)
        loop.session.set_reference(q, np.array([1.0, 0, 0, 0, 0, 0]), loop.t)
        loop.cycle(q)
        q = q + [1.0 * DT, 0, 0, 0, 0, 0]
    assert loop.answers[-1][2][0] == pytest.approx(1.0, abs=1e-9)
    for glitch in (1, limits.silence_cycles - 1):
        for _ in range(round(limits.new_session_gap / DT) + 1):  # a glitch again within new_session_gap ends it
            loop.session.set_reference(q, np.array([1.0, 0, 0, 0, 0, 0]), loop.t)
            loop.cycle(q)
            q = q + [1.0 * DT, 0, 0, 0, 0, 0]
        before = loop.answers[-1]
        for _ in range(glitch):
            loop.session.set_reference(q, np.array([1.0, 0, 0, 0, 0, 0]), loop.t)
            assert loop.cycle(q, motors='off') is None
            q = q + [1.0 * DT, 0, 0, 0, 0, 0]
        loop.session.set_reference(q, np.array([1.0, 0, 0, 0, 0, 0]), loop.t)
        after = loop.cycle(q)
        q = q + [1.0 * DT, 0, 0, 0, 0, 0]
        assert after is not None and loop.session.stats.ended == 0
        assert np.abs(after[1] - before[2]).max() <= limits.speed_step * (glitch + 1) + 1e-12
        assert after[1][0] == pytest.approx(1.0, abs=1e-9)  # it never slowed down
    for _ in range(2):  # glitches in a row (the arm braked meanwhile, say): the second ends the session
        loop.session.set_reference(q, np.array([1.0, 0, 0, 0, 0, 0]), loop.t)
        assert loop.cycle(q, motors='off') is None
        loop.cycle(q)
    assert loop.session.stats.ended == 1 and 'again within' in loop.session.stats.last_end
    # truncated datagrams: every strict prefix of a full message
    full = _datagram(q + [1.0 * DT, 0, 0, 0, 0, 0], loop.seqno + 1, loop.t + DT)
    whole = parse_robot(full)
    received, unusable = loop.session.stats.received, loop.link.stats.unusable
    accepted = 0
    for cut in range(len(full)):
        frame = loop.link.accept(full[:cut], CONTROLLER, loop.t)
        if frame is not None:
            accepted += 1
            assert frame.positions == whole.positions and frame.ready == whole.ready and frame.seqno == whole.seqno
    assert loop.session.stats.received == received
    assert loop.link.stats.unusable == unusable + len(full) - accepted and accepted < len(full)
    fault_table.record('egm', 'one (and two) motors-off messages at 1 rad/s; every truncation of a '
                       f'{len(full)}-byte EgmRobot', 2 + len(full), f'speed reference kept at 1.0 rad/s; '
                       f'{len(full) - accepted} truncations unusable, {accepted} parse to the whole message', '-',
                       '|dv| <= speed_step per cycle; the session untouched')


@pytest.mark.faults
def test_feedback_outside_the_working_range_is_never_a_state() -> None:
    """1e6 degrees (or the range plus more than feedback_margin) is counted out of range, named, not answered;
    within the margin it is still the robot's state."""
    loop = Loop()
    loop.cycle(START)
    received = loop.session.stats.received
    for joint, value in ((1, 1e6 * DEGREE), (4, UPPER[4] + 0.1 + 1e-6), (0, -math.inf)):
        q = START.copy()
        q[joint] = value
        loop.seqno, loop.t = loop.seqno + 1, loop.t + DT
        assert loop.send(_datagram(q, loop.seqno, loop.t)) is None
    assert loop.link.stats.out_of_range == 2 and loop.link.stats.unusable == 1  # -inf: not finite, unusable
    assert 'joint_5' in loop.link.stats.last_out_of_range and loop.session.stats.received == received
    q = START.copy()
    q[4] = UPPER[4] + 0.05
    assert loop.link.accept(_datagram(q, loop.seqno + 1, loop.t + DT), CONTROLLER, loop.t + DT) is not None
    fault_table.record('egm', 'feedback at 1e6 deg, at the range + margin + 1e-6 rad, -inf', 3,
                       'not answered, not a state; counted out of range (ERROR in diagnostics) or unusable', '-',
                       '0 answers to them')


def _exchange(fake: FakeController, session: EgmSession, k: int, t: float) -> float:
    """One controller cycle at time t: the fake's datagrams answered by the session; the largest joint_1 position
    reference sent (-inf for none)."""
    sent = -math.inf
    for _, data in fake.tick(t):
        answer = session.answer(parse_robot(data), t)
        if answer is not None:
            fake.receive(encode_sensor(k, t, *answer), t)
            sent = max(sent, answer[0][0])
    return sent


def _run_step(step: float, servo: ServoOptions) -> tuple[float, float, float, float]:
    """The irb140 under the fake controller's servo, a streamed reference `step` rad away on joint_1: (arm's max
    speed, its overshoot, the reference's overshoot, the final error) [rad/s, rad]."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    start = np.array([0.0, 0.2, -0.1, 0.0, 0.6, 0.0])
    fake = FakeController(arm, start, servo=servo)
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity']))
    target = start + [step, 0, 0, 0, 0, 0]
    speed, peak, reference_peak = 0.0, -math.inf, -math.inf
    for k in range(int(3.0 / fake.cycle)):
        t = k * fake.cycle
        if k >= 10:
            session.set_reference(target, None, t)
        reference_peak = max(reference_peak, _exchange(fake, session, k, t))
        speed, peak = max(speed, abs(fake.qd[0])), max(peak, fake.q[0])
    return speed, peak - target[0], reference_peak - target[0], abs(fake.q[0] - target[0])


@pytest.mark.faults
@pytest.mark.parametrize('step', [0.5, 1.0])
def test_a_step_is_travelled_within_the_speed_limit(step: float) -> None:
    """A reference 0.5 or 1 rad away (the probe's 250 rad/s step): the position reference is the integral of a
    speed reference ramped by speed_step and capped 2 speed_step below the limit (3.49 rad/s), so the fake's servo
    (speed feed-forward plus 20/s on the position error, each reference one cycle late) stays within the limit:
    it exceeds the reference speed by at most one ramp step. The reference never passes the target by more than
    one step's travel (speed_step dt); the arm overshoots by at most one cycle at the limit (v_max dt), and
    settles on the target."""
    speed, overshoot, reference_overshoot, error = _run_step(step, ServoOptions(pos_corr_gain=20.0))
    v_max = 3.4906585
    assert speed <= v_max, speed
    assert reference_overshoot <= 0.05 * NOMINAL_CYCLE + 1e-12, reference_overshoot
    assert overshoot <= v_max * NOMINAL_CYCLE, overshoot
    assert error < 1e-9
    fault_table.record('egm', f'a {step} rad step in the reference (irb140 joint_1, limit 3.49 rad/s)', 1,
                       f'arm max {speed:.3f} rad/s, overshoot {overshoot * 1e3:.1f} mrad', '-',
                       '<= 3.49 rad/s; overshoot <= v_max dt = 14 mrad')


def _trajectory(times, positions, velocities=None, stamp_ns: int = 0):
    from builtin_interfaces.msg import Time

    q = np.asarray(positions, dtype=float)
    qd = np.zeros_like(q) if velocities is None else np.asarray(velocities, dtype=float)
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return trajectory_message([f'joint_{i}' for i in range(1, N + 1)], Time(sec=sec, nanosec=nanosec),
                              np.asarray(times, dtype=float), q, qd, np.zeros_like(q))


CHECKS = TrajectoryChecks(JointLimits(LOWER, UPPER, VELOCITY), horizon=10.0, max_points=1000)
JOINTS = tuple(f'joint_{i}' for i in range(1, N + 1))
NOW = 1_000_000_000_000


@pytest.mark.faults
def test_trajectories_are_checked_whole() -> None:
    """Refused with the reason: 1 rad in 4 ms (250 rad/s implied; a point's own speed of 0 does not hide it), a
    point's speed above the limit, a start 100 s ahead (horizon 10 s), more than max_points points. A start 2 s
    ahead is reached from the current reference at constant speed: held exactly where it is when the first
    point is there, 0.2 rad away at 0.1 rad/s, never a jump when its time comes."""
    step = _trajectory([0.0, 0.004], [START, START + [1.0, 0, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match=r'joint_1 would move 250 rad/s between points 0 and 1'):
        ReceivedTrajectory.of(step, JOINTS, NOW, CHECKS)
    fast = _trajectory([0.0, 1.0], [START, START], velocities=[np.zeros(N), [0, 1.5, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match='point 1: joint_2 speed 1.5 rad/s above its limit'):
        ReceivedTrajectory.of(fast, JOINTS, NOW, CHECKS)
    later = _trajectory([0.0, 1.0], [START + 0.2, START + 0.2], stamp_ns=NOW + 100_000_000_000)
    with pytest.raises(ValueError, match='starts 100 s from now, beyond trajectory_horizon 10 s'):
        ReceivedTrajectory.of(later, JOINTS, NOW, CHECKS, START)
    many = _trajectory(np.arange(1001) * 0.01, np.tile(START, (1001, 1)))
    with pytest.raises(ValueError, match='1001 points, more than max_trajectory_points 1000'):
        ReceivedTrajectory.of(many, JOINTS, NOW, CHECKS)
    assert len(ReceivedTrajectory.of(many, JOINTS, NOW).times_ns) == 1001  # unchecked (pbrc_node) as before
    soon = NOW + 2_000_000_000
    same = ReceivedTrajectory.of(_trajectory([0.0], [START], stamp_ns=soon), JOINTS, NOW, CHECKS, START)
    for t in (NOW, NOW + 1_000_000_000, soon - 1):
        q, qd, _ = same.sample(t)
        assert np.array_equal(q, START) and not np.any(qd)
    away = ReceivedTrajectory.of(_trajectory([0.0], [START + 0.2], stamp_ns=soon), JOINTS, NOW, CHECKS, START)
    for fraction in (0.0, 0.25, 0.5, 0.999):
        q, qd, _ = away.sample(NOW + round(fraction * 2e9))
        assert np.allclose(q, START + 0.2 * fraction, rtol=0, atol=1e-12) and np.allclose(qd, 0.1, rtol=0, atol=1e-12)
    near = _trajectory([0.0], [START + 1.0], stamp_ns=NOW + 200_000_000)  # 1 rad in 0.2 s from where it is
    with pytest.raises(ValueError, match="5 rad/s between the robot's reference and point 0"):
        ReceivedTrajectory.of(near, JOINTS, NOW, CHECKS, START)
    # a point's own velocity carries it 0.9 rad away from the next point (a jump when that point's time comes),
    # or out of the working range before it: followed as extended, so refused
    carried = _trajectory([0.0, 1.0], [START, START], velocities=[[0.9, 0, 0, 0, 0, 0], np.zeros(N)])
    with pytest.raises(ValueError, match='point 0: joint_1 extended with its velocity and acceleration reaches 1 rad'):
        ReceivedTrajectory.of(carried, JOINTS, NOW, CHECKS)
    dense = _trajectory(np.arange(101) * 0.01, START + np.outer(np.arange(101) * 0.01, [0.9, 0, 0, 0, 0, 0]),
                        velocities=np.tile([0.9, 0, 0, 0, 0, 0], (101, 1)))
    assert len(ReceivedTrajectory.of(dense, JOINTS, NOW, CHECKS).times_ns) == 101  # consistent: followed
    fault_table.record('egm', 'trajectories: 1 rad in 4 ms, a point at 1.5x the speed limit, a start 100 s ahead, '
                       '1001 points over a limit of 1000, a first point 1 rad away 0.2 s ahead, a point whose '
                       'velocity misses the next by 0.9 rad', 6,
                       'refused whole with the joint, the points and the implied speed', '-',
                       'nothing followed; a start 2 s ahead reached at constant speed (0.1 rad/s)')


def test_stamps_never_go_back() -> None:
    """The controller's clock stepped 0.5 s back (and a second time 1 ms back) while messages keep arriving
    every 4 ms: stamps keep increasing, and step by the controller's 4 ms again after the step."""
    clock = ControllerClock()
    stamps, controller, arrival = [], 10.0, 1000.0
    for k in range(300):
        if k == 100:
            controller -= 0.5
        if k == 200:
            controller -= 0.001
        jitter = 0.0003 * (k % 7)
        stamp, lag = clock.stamp(round(controller * 1e9), round((arrival + jitter) * 1e9))
        stamps.append(stamp)
        assert lag >= 0.0
        controller, arrival = controller + DT, arrival + DT
    steps = np.diff(stamps)
    assert np.all(steps > 0)
    assert np.allclose(steps[110:195] * 1e-9, DT, rtol=0, atol=1e-9)
    assert stamps[150] * 1e-9 <= 1000.0 + 150 * DT + 0.0003 * 6 + 1e-9  # never ahead of the arrival


def test_the_reference_is_sampled_at_the_controller_cycle_not_at_the_arrival() -> None:
    """peek: the time a message stands for is its controller time plus the clock's offset, whatever its arrival
    jitter (up to 3 ms here), and reading it leaves the clock as it was: the next stamp is the same."""
    clock = ControllerClock()
    controller, arrival = 10.0, 1000.0
    assert clock.peek(round(controller * 1e9), round(arrival * 1e9)) == round(arrival * 1e9)  # before any message
    clock.stamp(round(controller * 1e9), round(arrival * 1e9))
    for k in range(1, 50):
        jitter = 0.003 * ((k * 5) % 7) / 6
        controller_ns, arrival_ns = round((controller + k * DT) * 1e9), round((arrival + k * DT + jitter) * 1e9)
        peeked = clock.peek(controller_ns, arrival_ns)
        assert peeked == controller_ns + round((arrival - controller) * 1e9)
        assert clock.stamp(controller_ns, arrival_ns)[0] == peeked


def test_the_answer_time_counts_the_wait_in_the_queue() -> None:
    """A datagram left 50 ms in the socket's queue: its arrival is the kernel's time stamp, 50 ms before it was
    read (the figure a flood of other datagrams in the queue makes grow)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as server, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
        server.bind(('127.0.0.1', 0))
        assert enable_receive_timestamps(server)
        # Linux turns its receive stamping on through deferred work: a datagram that arrives before that is
        # stamped when it is read (the driver enables it at start, long before the controller sends)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:  # until a datagram comes stamped on arrival: 10 ms before its read
            client.sendto(b'warm-up', server.getsockname())
            time.sleep(0.01)
            _, _, arrival_ns = receive(server)
            if time.time_ns() - arrival_ns >= 9_000_000:
                break
        client.sendto(b'egm', server.getsockname())
        time.sleep(0.05)
        data, source, arrival_ns = receive(server)
        waited = (time.time_ns() - arrival_ns) * 1e-9
        assert data == b'egm' and source[1] == client.getsockname()[1]
    # CLOCK_REALTIME (the stamp's clock) may be slewed by NTP meanwhile: 500 ppm at most, 25 us of the 50 ms
    assert waited >= 0.05 - 1e-4, waited


def _edge_run(cycles, streamed: bool) -> tuple[float, float, float]:
    """joint_1 of the irb140 driven into its upper end (pi) at full speed under the fake's servo, the controller's
    cycle taken from `cycles` in turn: a point at the end moving on at the speed limit (streamed), or a trajectory
    at 3 rad/s ending there. (reference's largest position - upper, arm's, arm's top speed)."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    upper, v_max = arm.limits['upper'][0], arm.limits['velocity'][0]
    start = np.array([0.0, 0.2, -0.1, 0.0, 0.6, 0.0])
    fake = FakeController(arm, start)
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity']))
    joints = tuple(arm.joint_names)
    checks = TrajectoryChecks(session.limits, 10.0, 10_000)
    times = np.arange(0.0, (upper - 0.0) / 3.0, 0.004)
    ramp = np.tile(start, (len(times) + 1, 1))
    ramp[:-1, 0], ramp[-1, 0] = 3.0 * times, upper
    speeds = np.zeros_like(ramp)
    speeds[:-1, 0] = 3.0
    trajectory = ReceivedTrajectory.of(_trajectory(np.append(times, upper / 3.0), ramp, speeds, NOW), joints, NOW,
                                       checks)  # its last point exactly where the 3 rad/s run reaches the end
    reference, arm_peak, top, t = -math.inf, -math.inf, 0.0, 0.0
    for k in range(1500):
        fake.cycle = cycles[k % len(cycles)]
        t += fake.cycle
        if streamed:
            session.set_reference(np.append(upper, start[1:]), np.array([v_max, 0, 0, 0, 0, 0]), t)
        else:
            q, qd, _ = trajectory.sample(NOW + round(t * 1e9))
            if session.set_reference(q, qd, t):
                break
        reference = max(reference, _exchange(fake, session, k, t))
        top, arm_peak = max(top, abs(fake.qd[0])), max(arm_peak, fake.q[0])
    return reference - upper, arm_peak - upper, top


@pytest.mark.faults
@pytest.mark.parametrize('pattern', ['4 ms', '3/5 ms', 'random 3-5 ms'])
@pytest.mark.parametrize('streamed', [True, False], ids=['point at the end moving on', 'trajectory into the end'])
def test_the_reference_never_leaves_the_working_range(pattern: str, streamed: bool) -> None:
    """Driven into the upper end of the range at speed, the reference brakes for it (the speed from which the ramp
    stops within the distance left, planned with the longest recent cycle, so a jittering cycle does not carry it
    past) and never passes it; the arm passes it by at most its servo's lag, one longest cycle at the speed limit;
    at a steady cycle the arm stays below the speed limit."""
    cycles = {'4 ms': [0.004], '3/5 ms': [0.003, 0.005],
              'random 3-5 ms': list(np.random.default_rng(3).uniform(0.003, 0.005, 997))}[pattern]
    reference, arm_past, top = _edge_run(cycles, streamed)
    assert reference <= 0.0, reference
    assert arm_past <= 3.4906585 * max(cycles), arm_past
    if pattern == '4 ms':
        assert top <= 3.4906585, top
    how = 'a point moving on past it' if streamed else 'a 3 rad/s trajectory'
    fault_table.record('egm', f'joint_1 into its upper end at speed ({how}; cycles {pattern})', 1,
                       f'reference past the end {reference * 1e3:+.3f} mrad, arm {arm_past * 1e3:.2f} mrad past, top '
                       f'{top:.3f} rad/s', '-', 'reference <= upper; arm <= v_max x the longest cycle')


def test_a_message_delayed_many_cycles_is_late_not_a_restart() -> None:
    """A message delivered 25 cycles late (its seqno and its controller time both 25 cycles behind) is late: not
    answered, the session goes on; a seqno far behind with a clock going on is a reset."""
    loop = Loop()
    old = None
    for k in range(40):
        data = _datagram(START + [0.001 * k, 0, 0, 0, 0, 0], loop.seqno + 1, loop.t + DT)
        old = data if k == 10 else old
        loop.seqno, loop.t = loop.seqno + 1, loop.t + DT
        loop.send(data)
    assert loop.send(old) is None
    assert loop.session.stats.late == 1 and loop.session.stats.ended == 0
    loop.seqno, loop.t = 3, loop.t + DT  # a reset: seqno far behind, the clock on
    assert loop.send(_datagram(START + [0.04, 0, 0, 0, 0, 0], loop.seqno, loop.t)) is None
    assert loop.session.stats.ended == 1 and 'reset' in loop.session.stats.last_end
    assert loop.cycle(START + [0.04, 0, 0, 0, 0, 0]) is not None  # the new session, on its second message


def test_a_robot_that_does_not_follow_ends_the_session() -> None:
    """The reference running max_position_deviation (0.35 rad) ahead of a robot that stays put ends the session:
    the next answer is the robot's position at zero speed."""
    loop = Loop()
    loop.cycle(START)
    target = START + [1.0, 0, 0, 0, 0, 0]
    ahead = 0.0
    for _ in range(200):
        loop.session.set_reference(target, None, loop.t)
        loop.cycle(START)
        if loop.session.stats.ended:
            break
        ahead = max(ahead, loop.answers[-1][1][0] - START[0])
    assert loop.session.stats.ended == 1 and 'not following' in loop.session.stats.last_end
    assert ahead <= LIMITS.max_position_deviation + VELOCITY[0] * DT  # judged at the next feedback: one answer on
    loop.session.set_reference(target, None, loop.t)
    positions, speeds = loop.cycle(START)  # the new session, on the second message that agrees
    assert np.array_equal(positions, START) and not np.any(speeds)


def test_a_ramp_the_servo_cannot_follow_is_refused() -> None:
    """speed_step per 4 ms above 0.8 of servo_acceleration (what the controller's servo follows) is refused with
    the largest step allowed: a servo that cannot follow the ramp lags it and then races past the speed limit."""
    with pytest.raises(ValueError, match=r'speed_step 0.08 .* at most 0.064'):
        SessionLimits(LOWER, UPPER, VELOCITY, speed_step=0.08, servo_acceleration=20.0)
    SessionLimits(LOWER, UPPER, VELOCITY, speed_step=0.064, servo_acceleration=20.0)


def _burst_run(target_q: float, lost: int, loss_at: int) -> tuple[float, float, float]:
    """joint_1 of the irb140 from -2.5 (or 0 toward its upper end) at full speed toward `target_q` under the fake's
    servo, `lost` messages in a row lost from seqno `loss_at`: (arm's top speed, its largest position, the
    reference's largest position)."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    start = np.array([-2.5 if target_q < 1.0 else 0.0, 0.2, -0.1, 0.0, 0.6, 0.0])
    fake = FakeController(arm, start)
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity']))
    target = start.copy()
    target[0] = target_q
    tick = fake.tick

    def lossy(t: float) -> list:
        sent = tick(t)  # the arm moves on either way
        return [] if loss_at <= fake.seqno < loss_at + lost else sent

    fake.tick = lossy
    top, peak, reference = 0.0, -math.inf, -math.inf
    for k in range(1, 900):
        t = k * fake.cycle
        session.set_reference(target, None, t)
        reference = max(reference, _exchange(fake, session, k, t))
        top, peak = max(top, abs(fake.qd[0])), max(peak, fake.q[0])
    assert np.abs(fake.q[0] - target_q) < 1e-6, 'reached'
    return top, peak, reference


@pytest.mark.faults
@pytest.mark.parametrize('lost', [2, 5, 20])
def test_a_burst_of_lost_messages_never_speeds_the_arm_up(lost: int) -> None:
    """Messages lost in a row while joint_1 runs at full speed (toward mid-range, and into its upper end): the
    robot goes on meanwhile under the last answer, its servo pulling it back toward that answer's position. The
    first message after more than LATE_WINDOW - 1 lost is not answered, the next takes up from the robot's own
    position and speed (two feedbacks a cycle apart): no race to catch up, the arm stays below its limit
    (3.49 rad/s; before this rule 3.88 after 20 lost), the reference within the range, the arm past the end by at
    most its servo's lag and one lost cycle (2 v_max dt)."""
    from irb_model.robots import load_robot

    v_max, upper = load_robot('irb140').limits['velocity'][0], load_robot('irb140').limits['upper'][0]
    worst_top, worst_past = 0.0, -math.inf
    for target_q, moments in ((0.0, (160, 220, 300)), (upper, (150, 185, 220))):
        for loss_at in moments:
            top, peak, reference = _burst_run(target_q, lost, loss_at)
            assert top <= v_max, (target_q, loss_at, top)
            assert reference <= upper
            if target_q == upper:
                assert peak - upper <= 2 * v_max * NOMINAL_CYCLE, (loss_at, peak - upper)
                worst_past = max(worst_past, peak - upper)
            worst_top = max(worst_top, top)
    fault_table.record('egm', f'{lost} EGM messages lost in a row at full speed (irb140 joint_1, mid-range and into '
                       'its upper end, 3 moments each)', 6, f'arm top {worst_top:.3f} rad/s, past the end '
                       f'{worst_past * 1e3:.1f} mrad', '-', '<= 3.49 rad/s; <= 2 v_max dt past the end')


@pytest.mark.faults
@pytest.mark.parametrize('before', [5, 20, 300])
def test_a_controller_restarting_its_seqno_and_clock_is_a_new_session(before: int) -> None:
    """The controller restarts after `before` messages from the same source with its seqno and its clock from
    zero (a second stream behind the first, in step with it): a new session at its feedback at zero speed, not
    the old one's ramp and not ignored as late messages; a replay of a message 1300 cycles old is never answered
    with its stale feedback."""
    loop = Loop()
    loop.t = 0.0
    target = START + [0.05, 0, 0, 0, 0, 0]  # the old session ramping toward it (the robot stays: within 0.35 rad)
    for _ in range(before):
        loop.session.set_reference(target, None, loop.t)
        loop.cycle(START)
    loop.seqno, loop.t = 0, 0.0
    moved = START + [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    answers = [loop.cycle(moved) for _ in range(4)]
    first = next(a for a in answers if a is not None)
    assert np.array_equal(first[0], moved) and not np.any(first[1]), first
    assert answers.index(first) <= 2 and loop.session.stats.ended == 1, loop.session.stats
    stale = _datagram(START - [0.9, 0, 0, 0, 0, 0], 10, 10 * DT)  # an old message replayed
    for _ in range(300):
        loop.cycle(moved)
    assert loop.send(stale) is None
    for _ in range(5):
        answer = loop.cycle(moved)
        assert answer is None or np.abs(answer[0] - moved).max() < 1e-12, answer
    fault_table.record('egm', f'controller restarted (seqno and clock from 0, same source) after {before} messages; '
                       'a 1300-cycle-old message replayed', 2, 'new session at the new feedback at 0 rad/s on its '
                       '2nd-3rd message; the replay never answered with its feedback', '-',
                       'no answer carries an old position or speed')
