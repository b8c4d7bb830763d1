"""The EGM codec and the sensor-side session, ROS-free: units at the boundary, messages
built from ABB's .proto, and every safety rule of irb_driver.session, with the fake controller in the loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_driver import egm_pb2
from irb_driver.egm import DEGREE, EgmError, encode_robot, encode_sensor, parse_robot, parse_sensor
from irb_driver.fake_controller import UNKNOWN_FIELD, FakeController, Faults, ServoOptions
from irb_driver.session import LATE_WINDOW, NOMINAL_CYCLE, EgmSession, SessionLimits

N = 6
LIMITS = SessionLimits(np.full(N, -2.0), np.full(N, 2.0), np.full(N, 1.0), speed_step=0.05, reference_timeout=0.1)
START = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -1.0])


def _frame(positions, seqno: int = 1, t: float = 0.0, **states):
    return parse_robot(encode_robot(seqno, t, positions, **states))


def test_robot_messages_from_the_proto_come_out_in_si_units() -> None:
    """An EgmRobot built with ABB's message classes (degrees, ms) parses to rad and s; states map to names."""
    message = egm_pb2.EgmRobot()
    message.header.seqno, message.header.tm = 42, 1234
    message.header.mtype = egm_pb2.EgmHeader.MSGTYPE_DATA
    message.feedBack.joints.joints.extend([90.0, -45.0, 0.0, 180.0, 30.0, -1.5])
    message.feedBack.cartesian.pos.x, message.feedBack.cartesian.pos.y, message.feedBack.cartesian.pos.z = 515, 0, 630
    message.motorState.state = egm_pb2.EgmMotorState.MOTORS_ON
    message.mciState.state = egm_pb2.EgmMCIState.MCI_RUNNING
    message.rapidExecState.state = egm_pb2.EgmRapidCtrlExecState.RAPID_RUNNING
    frame = parse_robot(message.SerializeToString())
    assert frame.seqno == 42 and frame.controller_time == pytest.approx(1.234)
    assert np.allclose(frame.positions, np.radians([90.0, -45.0, 0.0, 180.0, 30.0, -1.5]), rtol=0, atol=1e-15)
    assert frame.tool_position == pytest.approx((0.515, 0.0, 0.63)) and frame.ready
    message.motorState.state = egm_pb2.EgmMotorState.MOTORS_OFF
    assert not parse_robot(message.SerializeToString()).ready


def test_sensor_messages_carry_degrees_and_round_trip() -> None:
    """encode_sensor writes degrees and deg/s (read back with ABB's classes); parse_sensor returns rad."""
    positions, speeds = START, np.linspace(-0.5, 0.5, N)
    data = encode_sensor(7, 1.5, positions, speeds)
    message = egm_pb2.EgmSensor()
    message.ParseFromString(data)
    assert message.header.mtype == egm_pb2.EgmHeader.MSGTYPE_CORRECTION and message.header.tm == 1500
    assert np.allclose(message.planned.joints.joints, np.degrees(positions), rtol=0, atol=1e-12)
    assert np.allclose(message.speedRef.joints.joints, np.degrees(speeds), rtol=0, atol=1e-12)
    back = parse_sensor(data)
    assert np.allclose(back.positions, positions, atol=1e-15) and np.allclose(back.speeds, speeds, atol=1e-15)
    with pytest.raises(EgmError, match='finite'):
        encode_sensor(1, 0.0, [math.nan] * N, [0.0] * N)


def test_unknown_fields_are_skipped_and_garbage_is_refused() -> None:
    """A newer controller's extra field does not stop the parse; bytes that are no EgmRobot, or one without joint
    feedback, give EgmError with one line."""
    data = encode_robot(3, 0.0, START) + UNKNOWN_FIELD
    assert np.allclose(parse_robot(data).positions, START, atol=1e-15)
    for bad in (b'\xff\xff\xff\xff', b'', egm_pb2.EgmSensor().SerializeToString()):
        with pytest.raises(EgmError):
            parse_robot(bad)
    assert math.pi / 180 == DEGREE


def test_nothing_is_sent_until_the_robot_is_ready_and_the_first_answer_is_where_it_is() -> None:
    session = EgmSession(LIMITS)
    for seqno, states in enumerate(({'motors': 'off'}, {'rapid': 'stopped'}, {'mci': 'stopped'}), start=1):
        assert session.answer(_frame(START, seqno=seqno, **states), 0.0) is None
    assert session.stats.not_ready == 3
    positions, speeds = session.answer(_frame(START, seqno=4, t=0.004), 0.004)
    assert np.array_equal(positions, START) and not np.any(speeds)


def test_references_are_checked_and_what_goes_out_never_jumps() -> None:
    """Rule 3: NaN, out of range, too fast, wrong size refused (the previous reference kept); rule 5: a target
    1 rad away is approached at most velocity x dt per answer, the speed reference changing by at most speed_step,
    the position reference its integral."""
    session = EgmSession(LIMITS)
    session.answer(_frame(START), 0.0)
    for bad, why in ((np.full(N, np.nan), 'nan'), (START + [2.5, 0, 0, 0, 0, 0], 'working range'),
                     (START[:5], 'expected 6 position values')):
        assert why in session.set_reference(bad, None, 0.0)
    assert 'above its limit' in session.set_reference(START, np.full(N, 1.5), 0.0)
    assert session.guard.stats.rejected == 4 and session.stale
    target = START + 1.0 * np.array([1, -1, 0, 0, 0, 0])
    assert session.set_reference(target, np.full(N, 0.5), 0.0) == ''
    previous_positions, previous_speeds = START, np.zeros(N)
    for k in range(1, 20):
        t = k * NOMINAL_CYCLE
        positions, speeds = session.answer(_frame(START, seqno=k + 1, t=t), t)
        assert np.all(np.abs(positions - previous_positions) <= LIMITS.velocity * NOMINAL_CYCLE + 1e-12)
        assert np.all(np.abs(speeds - previous_speeds) <= LIMITS.speed_step + 1e-12)
        assert np.allclose(positions, previous_positions + speeds * NOMINAL_CYCLE, rtol=0, atol=1e-15)
        previous_positions, previous_speeds = positions, speeds
    # toward the targets of joints 1 and 2 (1 rad away: far beyond the ramp's stopping distance v^2 / (2 speed_step /
    # dt) = 0.03 rad) in steps of 0.05 up to the cap, the limit less 2 speed_step: 0.9 rad/s after 18 steps
    assert np.allclose(previous_speeds[:2], [0.9, -0.9], rtol=0, atol=1e-12)


def test_a_stale_reference_holds_at_zero_speed() -> None:
    """Rule 4: reference_timeout after the last reference the speed ramps down by speed_step per answer to zero
    and the position reference stops where that ramp ends (its integral: no step in either)."""
    session = EgmSession(LIMITS)
    session.answer(_frame(START), 0.0)
    session.set_reference(START + 0.01, np.full(N, 0.2), 0.0)
    t, k = 0.0, 1
    while t < 0.1:  # fresh
        t, k = t + NOMINAL_CYCLE, k + 1
        session.answer(_frame(START, seqno=k, t=t), t)
    previous_positions, previous_speeds = session.sent_positions, session.sent_speeds
    ramp = int(np.ceil(np.abs(previous_speeds).max() / LIMITS.speed_step))
    for j in range(10):
        t, k = t + NOMINAL_CYCLE, k + 1
        positions, speeds = session.answer(_frame(START, seqno=k, t=t), t)
        expected = np.sign(previous_speeds) * np.maximum(np.abs(previous_speeds) - LIMITS.speed_step, 0.0)
        assert np.allclose(speeds, expected, rtol=0, atol=1e-12)
        assert np.allclose(positions, previous_positions + speeds * NOMINAL_CYCLE, rtol=0, atol=1e-15)
        if j >= ramp:
            assert np.array_equal(positions, previous_positions) and not np.any(speeds)
        previous_positions, previous_speeds = positions, speeds
    assert session.stale and ramp >= 1


def test_seqno_gaps_resets_velocity_estimate_and_silence() -> None:
    """Lost messages are the seqno gaps; a jump back is a reset; the filtered difference converges to the true
    speed as (1 - alpha)^k (alpha = 1 - exp(-2 pi f_c dt)); silence after silence_cycles nominal cycles."""
    session = EgmSession(LIMITS)
    speed = np.linspace(-0.3, 0.3, N)
    seqnos = [1, 2, 3, 5, 6, 10, 11, 0, 1]  # 1 + 3 lost, then a reset
    for k, seqno in enumerate(seqnos):
        t = k * NOMINAL_CYCLE
        session.answer(_frame(START + speed * t, seqno=seqno, t=t), t)
    assert session.stats.lost == 4 and session.stats.resets == 1
    fresh = EgmSession(LIMITS)
    steps = 60
    for k in range(steps):
        t = k * NOMINAL_CYCLE
        fresh.answer(_frame(START + speed * t, seqno=k + 1, t=t), t)
    alpha = 1 - math.exp(-2 * math.pi * LIMITS.velocity_cutoff * NOMINAL_CYCLE)
    assert np.allclose(fresh.velocities, speed, rtol=0, atol=np.abs(speed).max() * (1 - alpha) ** (steps - 1) + 1e-9)
    last = (steps - 1) * NOMINAL_CYCLE
    assert not fresh.silent(last + 2.9 * NOMINAL_CYCLE) and fresh.silent(last + 3.1 * NOMINAL_CYCLE)


def test_late_messages_are_ignored_and_their_gap_is_not_counted_lost() -> None:
    """A seqno up to LATE_WINDOW behind the newest is a reordered or duplicated message: no answer, no feedback
    update (the newer one's position stays), and the gap it fills is no longer lost; further back is a reset."""
    session = EgmSession(LIMITS)
    answers = []
    for k, seqno in enumerate([1, 2, 4, 3, 5, 5, 6, 9, 7, 8, 10]):
        t = k * NOMINAL_CYCLE
        answers.append(session.answer(_frame(START + 1e-3 * seqno, seqno=seqno, t=1e-3 * seqno), t))
        if seqno == 3:
            assert np.allclose(session.positions, START + 4e-3, atol=1e-15), 'the newer feedback stays'
    assert [a is None for a in answers] == [False, False, False, True, False, True, False, False, True, True, False]
    assert session.stats.late == 4 and session.stats.lost == 0 and session.stats.resets == 0
    assert session.stats.received == 7
    session.answer(_frame(START, seqno=10 - LATE_WINDOW - 1, t=0.1), 0.1)
    assert session.stats.resets == 1 and session.stats.late == 4


def test_late_messages_across_a_wrap_a_long_gap_and_a_seqno_reset() -> None:
    """The 32-bit seqno wraps without a reset or a loss; after a gap of 6 the last LATE_WINDOW missing ones can
    still come late (and are taken off `lost`); an old message arriving after the counter was reset is late by
    the controller's clock, not a second reset, and its gap is not counted lost."""
    top = 0xFFFFFFFF
    session = EgmSession(LIMITS)
    t = 0.0
    for seqno in (top - 1, top, 0, 1):  # wrap
        t += NOMINAL_CYCLE
        session.answer(_frame(START, seqno=seqno, t=t), t)
    assert (session.stats.lost, session.stats.resets, session.stats.late) == (0, 0, 0)
    t += NOMINAL_CYCLE
    session.answer(_frame(START, seqno=8, t=t), t)  # 2..7 lost
    assert session.stats.lost == 6
    for seqno in (7, 6, 5):  # the last LATE_WINDOW of them arrive late
        assert session.answer(_frame(START, seqno=seqno, t=t - (8 - seqno) * NOMINAL_CYCLE), t) is None
    assert session.stats.lost == 6 - LATE_WINDOW and session.stats.late == LATE_WINDOW
    t += NOMINAL_CYCLE
    session.answer(_frame(START, seqno=0, t=t), t)  # the controller resets its counter
    assert session.stats.resets == 1
    assert session.answer(_frame(START, seqno=9, t=t - NOMINAL_CYCLE), t) is None  # sent before the reset
    t += NOMINAL_CYCLE
    session.answer(_frame(START, seqno=1, t=t), t)
    assert session.stats.resets == 1 and session.stats.late == LATE_WINDOW + 1
    assert session.stats.lost == 6 - LATE_WINDOW


def test_delayed_and_reordered_messages_neither_lose_nor_jump() -> None:
    """The fake controller delaying 10 % and reordering 10 % of its messages (seeded): every message that
    arrives after a newer one is counted late and none lost, none is a reset, and the arm still reaches its target
    without exceeding the session's speed limit (what goes out never jumps, whatever order the feedback comes in)."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    start = np.array([0.0, 0.2, -0.1, 0.0, 0.6, 0.0])
    fake = FakeController(arm, start, faults=Faults(delay=0.1, reorder=0.1), seed=7)
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], np.full(6, 0.5)))
    target = start + [0.2, -0.2, 0.0, 0.0, 0.0, 0.0]
    previous, newest, out_of_order = None, 0, 0
    for k in range(500):
        t = k * fake.cycle
        if k >= 10:
            session.set_reference(target, None, t)
        for seqno, data in fake.tick(t):
            out_of_order += seqno < newest
            newest = max(newest, seqno)
            answer = session.answer(parse_robot(data), t)
            if answer is not None:
                fake.receive(encode_sensor(k, t, *answer), t)
                if previous is not None:
                    assert np.all(np.abs(answer[0] - previous) <= 0.5 * 2 * fake.cycle + 1e-12)
                previous = answer[0]
    assert fake.reordered > 20 and fake.delayed > 20, (fake.reordered, fake.delayed)
    assert session.stats.late == out_of_order > 20 and session.stats.lost == 0 and session.stats.resets == 0
    assert np.abs(fake.q - target).max() < 1e-3


def test_the_fake_controller_follows_the_session_without_a_jump() -> None:
    """The fake controller (the irb140 model under its servo) and the session in one loop, no UDP: before a
    reference the arm stays where it started (to rounding); then it reaches a target 0.2 rad away within 1e-3 rad,
    never faster than the session's limit; its torque log is the model's inverse dynamics along the motion."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    start = np.array([0.0, 0.2, -0.1, 0.0, 0.6, 0.0])
    limits = SessionLimits(arm.limits['lower'], arm.limits['upper'], np.full(6, 0.5))
    fake = FakeController(arm, start, servo=ServoOptions(pos_corr_gain=20.0, max_speed_deviation=20.0))
    session = EgmSession(limits)
    target = start + [0.2, -0.2, 0.0, 0.0, 0.0, 0.0]
    for k in range(400):
        t = k * fake.cycle
        if k == 50:
            assert np.abs(fake.q - start).max() < 1e-12  # 0.2 s of answers and not a move
            session.set_reference(target, None, t)
        for _, data in fake.tick(t):
            answer = session.answer(parse_robot(data), t)
            if answer is not None:
                fake.receive(encode_sensor(k, t, *answer), t)
        if k >= 50:
            session.set_reference(target, None, t)  # streamed
        assert np.abs(fake.qd).max() <= 0.5 + 20.0 * fake.cycle + 1e-9
    assert np.abs(fake.q - target).max() < 1e-3
    t, torque = fake.torque_log[-1]
    assert np.allclose(torque, arm.inverse_dynamics(fake.q, fake.qd, np.zeros(6)), atol=1e-6)


def test_the_codec_session_and_fake_controller_do_not_import_ros(run_process) -> None:
    import sys

    code = ('import sys, irb_driver.egm, irb_driver.session, irb_driver.fake_controller; '
            'print(any(m.startswith("rclpy") for m in sys.modules))')
    result = run_process([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == 'False'


@pytest.mark.parametrize('stall_share', [0.0, 0.005])
def test_the_real_robot_workflow_identifies_the_arm_from_the_torque_log(tmp_path, stall_share: float) -> None:
    """The fake controller runs the IRB 140's designed excitation (irb_ident/config/excitations/irb140.yaml) through the
    session; the joint log is stamped on another clock (12.345 s apart) and written as a bag; merge_torque finds
    the offset (to a tenth of the 4 ms step: the parabola through the correlation peak) and puts the torque log in;
    irb-identify's arm identification on the merged bag then explains the torque to 5 % RMS on every joint of
    the held-out last 30 % (the log is the model's own torque plus 0.05 N m noise: what remains is that noise,
    the 250 Hz sampling and the velocity estimate).

    With `stall_share` of the cycles starting a stall of the PC's side (2-30 cycles without answers, as a loaded
    machine gives them: the controller coasts on its last reference, then its servo jerks back at its 200 rad/s^2),
    the same 5 %: the jerks are the arm's real motion and its torque, which the model explains when the torque
    passes the same filters as the position (before that rule a loaded run's held-out error was 12-26 %)."""
    from irb_bags import write_arm_bag
    from irb_bags.torque_merge import merge_torque
    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_ident.pipeline import ArmSpec, identify_bag
    from irb_model.resources import config_path
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    trajectory = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm)
    fake = FakeController(arm, trajectory.start, servo=ServoOptions(pos_corr_gain=50.0, max_speed_deviation=200.0,
                                                                    torque_noise=0.05), seed=4)
    # speed_step 0.25 rad/s a cycle (62 rad/s^2, within the servo's 200): the excitation's accelerations (at most
    # 13 rad/s^2) are followed without lag, and its speeds (at most 4.9 rad/s, joint_4) stay below the cap, the
    # limits less 0.5 rad/s
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity'],
                                       speed_step=0.25, servo_acceleration=200.0))
    offset, times, positions, velocities = 12.345, [], [], []
    steps = round(2 * trajectory.period / fake.cycle)
    rng, stalled_until, stalls = np.random.default_rng(11), -1, 0
    for k in range(steps + 1):
        t = k * fake.cycle
        q_d, qd_d, _ = trajectory.sample(np.array([t]))
        if k:
            session.set_reference(q_d[0], qd_d[0], t)
        if k > stalled_until and rng.random() < stall_share:
            stalled_until, stalls = k + int(rng.integers(2, 31)), stalls + 1
        for _, data in fake.tick(t):
            frame = parse_robot(data)
            answer = session.answer(frame, t)
            if answer is not None and k > stalled_until:
                fake.receive(encode_sensor(k, t, *answer), t)
            times.append(t + offset)
            positions.append(frame.positions)
            velocities.append(session.velocities.copy())
    joints = arm.joint_names
    bag = write_arm_bag(tmp_path / 'joints', np.array(times), np.array(positions), np.array(velocities),
                        np.zeros((len(times), 6)), joints)
    torque_csv = tmp_path / 'torque.csv'
    fake.write_torque_log(torque_csv, joints)
    report = merge_torque(bag, torque_csv, tmp_path / 'merged', arm)
    assert abs(report.offset - offset) < 0.1 * fake.cycle and report.correlation > 0.9, report
    result = identify_bag(tmp_path / 'merged', ArmSpec(arm, holdout=0.3), judge=False).result
    assert (stalls > 10) == (stall_share > 0), stalls
    assert max(result.validation_metrics.rel_rmse) < 0.05, result.validation_metrics


def test_merge_torque_refuses_a_torque_log_of_another_run(tmp_path) -> None:
    """A torque log that is noise against this joint log (no alignment explains it) is refused in one line, and a
    log missing a joint is named."""
    from irb_bags import BagError, write_arm_bag
    from irb_bags.torque_merge import merge_torque
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    t = np.arange(0.0, 8.0, 0.004)
    q = START + 0.3 * np.sin(np.outer(t, np.linspace(0.5, 1.5, N)))
    qd = 0.3 * np.linspace(0.5, 1.5, N) * np.cos(np.outer(t, np.linspace(0.5, 1.5, N)))
    bag = write_arm_bag(tmp_path / 'joints', t, q, qd, np.zeros_like(q), arm.joint_names)
    noise = np.random.default_rng(0).standard_normal((len(t), N))
    log = tmp_path / 'other.csv'
    log.write_text('time,joint,torque\n' + ''.join(f'{a:.3f},{j},{noise[k, i]:.5f}\n' for k, a in enumerate(t)
                                                   for i, j in enumerate(arm.joint_names)))
    with pytest.raises(BagError, match='does not match'):
        merge_torque(bag, log, tmp_path / 'merged', arm)
    partial = tmp_path / 'partial.csv'
    partial.write_text('time,joint,torque\n0.0,joint_1,1.0\n0.004,joint_1,1.0\n')
    with pytest.raises(BagError, match='no torque of joint_2'):
        merge_torque(bag, partial, tmp_path / 'merged2', arm)
