"""sim_node and pd_node as real processes over DDS, each test on its own ROS_DOMAIN_ID; sim_node's parameter
checks, --help and trajectory logs in process."""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from std_msgs.msg import Float64MultiArray

from irb_common.effort import unsolicited_zero
from irb_common.observer import Observer, real_time_drift
from irb_model import JOINT_NAMES, Joint6Plant, PlantSimulator, load_joint6_params
from irb_model.errors import InputError
from irb_sim.backends import ArmBackend, Joint6Backend, declare_from, resolve
from irb_sim.sim_node import main as sim_node_main

TABLE_3_2 = load_joint6_params()
DT = 1e-3
CONFIG = Path(__file__).resolve().parents[1] / 'src' / 'irb_sim' / 'config'  # the shipped sim_node*.yaml


def wait_for_states(observer: Observer, process, count: int = 1, timeout: float = 30.0) -> None:
    ok = observer.spin_until(lambda: len(observer.states) >= count, timeout)
    assert ok, f'no /joint_states within {timeout} s; node output:\n{process.output()}'


def test_realtime_rate_names_units_and_time_base(launch, observer) -> None:
    hold = [0.1, -0.2, 0.3, -0.4, 0.5]
    sim = launch('sim_node', {'rate': 1000.0, 'initial_position': 0.3, 'hold_positions': hold, 'seed': 1})
    wait_for_states(observer, sim)
    # The /clock subscription may match a little after /joint_states (discovery is per topic): wait for both.
    assert observer.spin_until(lambda: observer.clock_ns, 10.0), sim.output()
    before = observer.latest_report('sim_node', wait=5.0)
    overruns_before, lag_before = int(before.get('overruns', 0)), float(before.get('lag', 0.0))
    observer.states.clear()
    observer.spin_for(5.0)
    states = observer.states
    drift, span = real_time_drift(states)
    assert span > 2.5, 'at least 2.5 s of states between the windows'
    # 1 % of real time over the span (>= 25 ms) is far above the envelope's jitter (~1 ms: the 1 ms step). Never
    # ahead; behind only by what the simulator says: its `lag` (steps due and not taken: the machine gave it less
    # than it needs) and its overruns (a pause beyond its 0.5 s catch-up limit, skipped and counted).
    assert drift > -0.01 * span, f'simulated time runs {1 - drift / span:.4f} x real time: ahead'
    after = observer.latest_report('sim_node', wait=5.0)
    overran = int(after.get('overruns', 0)) > overruns_before
    unexplained = drift - (float(after.get('lag', 0.0)) - lag_before)
    assert unexplained < 0.01 * span or overran, \
        f'simulated time runs {1 - drift / span:.4f} x real time, lag {after.get("lag")} s, no overrun reported'

    for s in states:
        assert s.name == list(JOINT_NAMES)
        assert len(s.position) == len(s.velocity) == len(s.effort) == 6
        assert s.position[:5] == hold and s.velocity[:5] == [0.0] * 5
    stamps = np.array([s.stamp_ns for s in states])
    steps = np.diff(stamps)
    assert np.all(steps % 1_000_000 == 0) and np.all(steps > 0), 'stamps are the simulated 1 ms grid'
    assert np.mean(steps == 1_000_000) > 0.99, 'nearly every step reaches a reliable subscriber'
    clock = set(observer.clock_ns)
    common = stamps[(stamps >= min(clock)) & (stamps <= max(clock))]
    assert len(common) > 0.9 * len(stamps) and set(common) <= clock, '/clock carries the stamps\' simulated time'

    # No commands: the watchdog holds zero torque, so joint_6 swings freely from 0.3 rad under gravity.
    # The published numbers must be the model's radians and rad/s at the stamped time.
    offline = PlantSimulator(Joint6Plant(TABLE_3_2), dt=DT, initial_position=0.3)
    by_step = {round(s.stamp_ns / 1e6): s for s in states}
    last = max(by_step)
    for step in range(last + 1):
        if step in by_step:
            sample = by_step[step]
            assert sample.position[5] == pytest.approx(offline.position, abs=1e-12)
            assert sample.velocity[5] == pytest.approx(offline.velocity, abs=1e-12)
            assert sample.effort[5] == 0.0
        offline.step(0.0)


PD_SINE = {'reference.type': 'sine', 'gravity_compensation': True}


def _true_plant(seed: int) -> dict:
    return {'mode': 'lockstep', 'duration': 2.0, 'seed': seed, 'payload': 'broom', 'cable.enabled': True,
            'stribeck.static_level': 0.3, 'noise.position_std': 1e-4, 'noise.velocity_std': 1e-3,
            'noise.position_resolution': 1e-5, 'noise.torque_std': 0.5}


def _pd_run(launch, log, seed: int, name: str) -> dict[str, np.ndarray]:
    # (a 10 s stall timeout: one answer delayed by a pause of this machine must not end the lockstep)
    sim = launch('sim_node', {**_true_plant(seed), 'trajectory_log': str(log), 'lockstep_stall_timeout': 10.0},
                 name=f'sim-{name}')
    controller = launch('pd_node', PD_SINE, name=f'pd-{name}')
    assert sim.wait(timeout=120) == 0, sim.output()
    controller.stop()
    with np.load(log) as data:
        return {**{key: data[key] for key in data.files}, 'output': sim.output()}


def test_lockstep_runs_are_identical_for_a_seed(launch, tmp_path) -> None:
    first = _pd_run(launch, tmp_path / 'a.npz', seed=7, name='a')
    second = _pd_run(launch, tmp_path / 'b.npz', seed=7, name='b')
    other = _pd_run(launch, tmp_path / 'c.npz', seed=8, name='c')
    assert len(first['t']) == 2001  # t = 0, 1 ms, ..., 2 s
    for process_output in (first['output'], second['output']):
        assert 'lockstep stalls 0' in process_output, 'a stall would make the run real-time, not lockstep'
    for key in ('t', 'q', 'qd', 'q_measured', 'qd_measured', 'effort'):
        assert np.array_equal(first[key], second[key]), key
    assert not np.array_equal(first['q_measured'], other['q_measured'])
    assert not np.array_equal(first['effort'], np.zeros_like(first['effort'])), 'the controller acted'


def test_composed_lockstep_equals_two_processes(launch, compose, tmp_path) -> None:
    separate = _pd_run(launch, tmp_path / 'separate.npz', seed=3, name='separate')
    log = tmp_path / 'composed.npz'
    composed = compose({'sim_node': {**_true_plant(3), 'trajectory_log': str(log)}, 'pd_node': PD_SINE})
    assert composed.wait(timeout=120) == 0, composed.output()
    with np.load(log) as data:
        for key in ('t', 'q', 'qd', 'q_measured', 'qd_measured', 'effort'):
            assert np.array_equal(data[key], separate[key]), key


def test_lockstep_pd_follows_the_closed_form_sampled_response(launch, tmp_path) -> None:
    # Linear plant (k1 = k3 = k4 = 0): q'' = -k2 q' + ku u; PD u_k = kp (r - q_k) - kd q'_k on the sample q_k,
    # held over [t_k, t_k+1). The exact sampled closed loop is x_{k+1} = (Ad - Bd K) x_k + Bd kp r.
    k2, ku, kp, kd, r, duration = TABLE_3_2.k2, TABLE_3_2.ku, 100.0, 20.0, 0.5, 3.0
    log = tmp_path / 'pd.npz'
    sim = launch('sim_node', {'mode': 'lockstep', 'duration': duration, 'trajectory_log': str(log),
                              'k1': 0.0, 'k3': 0.0, 'k4': 0.0})
    controller = launch('pd_node', {'kp': kp, 'kd': kd, 'reference.position': r})
    assert sim.wait(timeout=120) == 0, sim.output()
    controller.stop()
    with np.load(log) as data:
        t, q = data['t'], data['q']
    a = np.array([[0.0, 1.0], [0.0, -k2]])
    b = np.array([[0.0], [ku]])
    augmented = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 3))]]) * DT)
    ad, bd = augmented[:2, :2], augmented[:2, 2:]
    x = np.zeros(2)
    predicted = [0.0]
    for _ in range(len(t) - 1):
        u = kp * (r - x[0]) - kd * x[1]
        x = ad @ x + bd[:, 0] * u
        predicted.append(x[0])
    # RK4 differs from the exact flow by at most N (|A| dt)^5 / 120 relative (|A| <= k2 + 1 here): ~1e-13 rad;
    # 1e-9 leaves room for rounding over 3000 steps and nothing else.
    assert np.max(np.abs(q - np.array(predicted))) < 1e-9
    # Against the continuous-time PD response the sampling adds an O(dt) lag: bounded by r wn dt.
    wn = math.sqrt(ku * kp)
    zeta = (k2 + ku * kd) / (2 * wn)
    wd = wn * math.sqrt(1 - zeta**2)
    continuous = r * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))
    assert np.max(np.abs(q - continuous)) < r * wn * DT
    assert abs(q[-1] - r) < 1e-3 * r  # converged: 3 s is 20 time constants 1/(zeta wn) = 0.15 s


def test_bad_commands_fall_back_and_watchdog_zeroes(launch, observer) -> None:
    watchdog, rate = 0.2, 1000.0
    sim = launch('sim_node', {'watchdog_timeout': watchdog, 'rate': rate, 'effort_limit': 150.0,
                              'diagnostics_period': 0.2})
    wait_for_states(observer, sim)
    observer.command_publisher()

    def stream(data: list[float], seconds: float) -> int:
        sent, end = 0, time.monotonic() + seconds
        while time.monotonic() < end:
            observer.publish(data)
            sent += 1
            observer.spin_for(0.01)
        return sent

    stream([10.0], 0.5)
    observer.publish([20.0])  # the last valid command
    observer.spin_for(0.01)
    bad = stream([math.nan], 0.5) + stream([1.0, 2.0], 0.5)
    observer.spin_for(0.3)
    stream([1000.0], 0.3)
    observer.spin_for(0.3)

    by_stamp = {s.stamp_ns: s.effort[5] for s in observer.states}
    stamps = sorted(by_stamp)
    assert np.all(np.diff(stamps) == 1_000_000), 'every step heard (the run below is counted in steps)'
    efforts = [by_stamp[k] for k in stamps]
    assert set(efforts) <= {0.0, 10.0, 20.0, 150.0}, 'no rejected value ever reaches the plant'
    # Rejected commands keep the last valid one until it is `watchdog` s old (simulated time): 20 N m is applied
    # on exactly the steps whose age is 0 .. watchdog, then zero. (Were a rejection to zero the torque, 20 N m
    # would last about 10 steps, the gap before the first bad command.)
    first = efforts.index(20.0)
    run = next(i for i in range(first, len(efforts)) if efforts[i] != 20.0) - first
    assert run in (round(watchdog * rate), round(watchdog * rate) + 1), run
    assert efforts[first + run] == 0.0
    assert 150.0 in efforts, 'effort saturates at effort_limit'
    values = observer.latest_diagnostic_values()
    assert int(values['commands_rejected']) == bad
    assert int(values['saturated_steps']) > 0
    assert 'rejected command' in sim.output()


def test_lockstep_stall_steps_on_with_zero_torque(launch, observer) -> None:
    watchdog = 0.2
    sim = launch('sim_node', {'mode': 'lockstep', 'watchdog_timeout': watchdog, 'lockstep_stall_timeout': 0.2,
                              'diagnostics_period': 0.2})
    controller = launch('pd_node', {'reference.position': 0.5})
    wait_for_states(observer, sim, count=500)
    controller.stop(signal.SIGKILL)
    observer.spin_for(3.0)
    # After the controller dies the simulator waits `watchdog` s, then steps on in real time; the last command
    # stays in force for `watchdog` s of simulated time, then the torque is zero. Judged by stamps (simulated
    # time), so a subscriber that lags behind cannot blur the result: the last 1.5 s are well past both.
    stamps = np.array([s.stamp_ns for s in observer.states]) * 1e-9
    tail = [s for s, t in zip(observer.states, stamps, strict=True) if t > stamps.max() - 1.5]
    # Stalled, it steps in real time: over its stalled diagnostics, simulated time advances as much as their
    # wall-clock stamps. Pacing runs on a 20 ms tick and a starved process catches up late, so a report's
    # sim_time can only trail its due time: the upper envelope of sim_time - stamp over the first and the last
    # third of the reports is the pacing offset there (30 ms at each end for the tick and callback latency).
    # Behind by more only where the simulator skipped a pause beyond its 0.5 s catch-up limit and said so.
    reports = observer.stamped_reports('sim_node')
    stalled = np.array([(float(v['sim_time']) - stamp) for stamp, v in reports if v['phase'] == 'stalled'])
    assert len(stalled) >= 6, reports
    third = len(stalled) // 3
    drift = stalled[-third:].max() - stalled[:third].max()
    assert drift < 0.06, ('ahead of real time', drift, stalled)
    lags = [float(v.get('lag', 0.0)) for _, v in reports if v['phase'] == 'stalled']
    unexplained = -drift - (lags[-1] - lags[0])  # behind by more than its own reported lag grew
    assert unexplained < 0.06 or reports[-1][1]['overruns'] != '0', ('behind real time, not reported', drift, lags)
    nonzero = [(s.stamp_ns, s.effort[5]) for s in tail if s.effort[5] != 0.0]
    assert not nonzero, (nonzero[:5], len(nonzero), sim.output())
    assert any(d.message.startswith('lockstep stalled') for d in observer.diagnostics)


def test_lockstep_takes_no_unsolicited_command_as_an_answer(launch, observer) -> None:
    """A controller's watchdog zero (marked unsolicited, irb_common.effort) must not step a lockstep simulator:
    otherwise every later answer would be taken for the next state's and the loop would run one step late."""
    sim = launch('sim_node', {'mode': 'lockstep', 'lockstep_stall_timeout': 5.0})
    wait_for_states(observer, sim)

    def newest_stamp() -> int:
        return max(s.stamp_ns for s in observer.states)

    def publish_unsolicited() -> None:
        observer.command_publisher().publish(unsolicited_zero())

    for _ in range(3):  # in the handshake: not an answer, so the run does not start
        publish_unsolicited()
        observer.spin_for(0.1)
    observer.spin_for(0.4)  # longer than handshake_settle (0.2 s)
    assert newest_stamp() == 0, sim.output()
    observer.publish([1.0])  # a real answer: settles, then steps to t = 1 ms
    assert observer.spin_until(lambda: newest_stamp() == 1_000_000, 5.0), sim.output()
    for _ in range(3):  # running: still no step
        publish_unsolicited()
        observer.spin_for(0.1)
    assert newest_stamp() == 1_000_000
    observer.publish([2.0])  # the answer to t = 1 ms: exactly one step, applying 2 N m
    assert observer.spin_until(lambda: newest_stamp() == 2_000_000, 5.0), sim.output()
    observer.spin_for(0.2)
    latest = max(observer.states, key=lambda s: s.stamp_ns)
    assert latest.stamp_ns == 2_000_000 and latest.effort[5] == 2.0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_shutdown_is_clean_and_controller_leaves_zero(launch, observer, sig) -> None:
    sim = launch('sim_node', {})
    controller = launch('pd_node', {'reference.position': 1.0})
    wait_for_states(observer, sim, count=200)
    observer.spin_until(lambda: len(observer.commands) > 100, 10.0)
    assert observer.commands[-1][0] != 0.0
    assert controller.stop(sig) == 0
    # (the states and commands queued meanwhile come first: wait for the last one)
    assert observer.spin_until(lambda: observer.commands[-1] == [0.0], 10.0), 'pd_node sends an explicit zero'
    assert sim.stop(sig) == 0
    for process in (sim, controller):
        text = process.output()
        assert 'Traceback' not in text and 'terminate called' not in text, text


@pytest.mark.parametrize(('given', 'message'), [
    ({'rate': 0.0}, 'rate = 0.0 is outside [1, 10000]'), ({'joints': ['joint_1']}, "joints = 'joint_1' is not one"),
    ({'payload': 'anvil'}, "payload = 'anvil' is not one of empty"), ({'k2': -1.0}, 'k2 = -1.0 is outside'),
    ({'mode': 'fast'}, "mode = 'fast' is not one of realtime | lockstep"),
    ({'hold_positions': [0.0] * 4}, 'hold_positions needs 5 values'),
    ({'joints': ['joint_6', 'joint_6']}, "joints must list the simulated joints ['joint_6'] once each"),
    ({'robot': 'irb140', 'joints': ['joint_7']}, "joints = 'joint_7' is not one of joint_1"),
    ({'robot': 'irb140', 'cable.enabled': True},
     'cable.enabled applies to the joint-6 simulator only (robot:=irb140 simulates the whole arm)'),
    ({'robot': 'irb140', 'k1': 0.1, 'effort_limit': 10.0}, 'effort_limit, k1 apply to the joint-6 simulator only'),
    ({'initial_positions': [0.0] * 6}, 'initial_positions applies to the whole-arm simulator only'),
    ({'tf_rate': 10.0}, 'tf_rate applies to the whole-arm simulator only'),
], ids=['rate', 'joints', 'payload', 'k2', 'mode', 'hold-length', 'joints-twice', 'arm-joints', 'arm-cable',
        'arm-two', 'joint6-initial-positions', 'joint6-tf-rate'])
def test_bad_parameters_are_refused_in_one_line(given, message) -> None:
    """The checks sim_node runs at start-up (irb_sim.backends.resolve), on a plain mapping: in range, of this
    back-end, a combination it can simulate."""
    with pytest.raises(InputError) as refused:
        resolve(declare_from(given), given)
    assert message in str(refused.value) and '\n' not in str(refused.value), str(refused.value)


def test_arm_combinations_are_checked_against_the_description() -> None:
    given = {'robot': 'irb140', 'initial_positions': [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]}  # joint 3 beyond +50 deg
    backend, values = resolve(declare_from(given), given)
    with pytest.raises(InputError, match='robot irb140: initial_positions outside the working range of joint_3'):
        backend.build(values)
    given = {'robot': 'no_such_robot'}
    backend, values = resolve(declare_from(given), given)
    with pytest.raises(InputError, match='robot no_such_robot'):
        backend.build(values)


def test_defaults_select_the_back_end_and_its_parameters() -> None:
    joint6, values = resolve(declare_from({}), ())
    assert isinstance(joint6, Joint6Backend) and values['joints'] == ['joint_6']
    assert (values['k1'], values['ku'], values['payload']) == (TABLE_3_2.k1, TABLE_3_2.ku, 'empty')
    assert 'initial_positions' not in values and 'tf_rate' not in values
    arm, values = resolve(declare_from({'robot': 'irb140', 'rate': 500}), ('robot', 'rate'))
    assert isinstance(arm, ArmBackend) and values['joints'] == list(JOINT_NAMES)
    assert values['rate'] == 500.0 and isinstance(values['rate'], float)  # an integer literal for a float
    assert 'effort_limit' not in values and 'cable.enabled' not in values and 'model_file' not in values
    assert {'payload', 'noise.torque_std', 'seed', 'watchdog_timeout'} <= set(values)


def _flat(parameters: dict, prefix: str = '') -> dict:
    """A params file's nested groups as the dotted names rclpy gives them (cable: {enabled: x} -> cable.enabled)."""
    flat = {}
    for key, value in parameters.items():
        if isinstance(value, dict):
            flat |= _flat(value, f'{prefix}{key}.')
        else:
            flat[f'{prefix}{key}'] = value
    return flat


@pytest.mark.parametrize('config', sorted(p.name for p in CONFIG.glob('sim_node*.yaml')))
def test_shipped_config_files_build_their_robot(config) -> None:
    given = _flat(yaml.safe_load((CONFIG / config).read_text())['sim_node']['ros__parameters'])
    backend, values = resolve(declare_from(given), given)
    robot = backend.build(values)
    assert isinstance(backend, ArmBackend) == (config != 'sim_node.yaml')
    assert robot.joints == tuple(values['joints'])


def _help(capsys, *args: str) -> str:
    assert sim_node_main(['sim_node', '--help', *args]) == 0
    return capsys.readouterr().out


def test_help_lists_the_common_parameters_and_those_of_the_chosen_back_end(capsys) -> None:
    joint6 = _help(capsys)
    arm = _help(capsys, 'robot:=irb140')
    assert arm == _help(capsys, '--ros-args', '-p', 'robot:=irb140')

    def names(text: str) -> set[str]:
        table = text.split('parameters:\n', 1)[1].split('\n\n', 1)[0]
        return {line.split()[0] for line in table.splitlines() if line[2] != ' '}

    common = {'robot', 'mode', 'rate', 'joints', 'duration', 'watchdog_timeout', 'noise.position_std', 'seed',
              'publish_clock', 'diagnostics_period', 'handshake_period', 'handshake_settle',
              'lockstep_stall_timeout', 'trajectory_log', 'payload'}
    assert common <= names(joint6) and common <= names(arm)
    assert {'k1', 'ku', 'g', 'model_file', 'cable.enabled', 'grasp.enabled', 'stribeck.static_level',
            'hold_positions', 'initial_position', 'effort_limit'} <= names(joint6) - names(arm)
    assert names(arm) - names(joint6) == {'initial_positions', 'tf_rate'}
    assert 'sim_node --help robot:=irb140' in joint6 and 'docs/arm.md' in arm


def test_trajectory_logs_of_both_back_ends(tmp_path) -> None:
    """The joint-6 log is the arm's for n = 1 (1-D columns) plus the grasp's slip and payload_lost."""
    for given, n in (({'payload': 'broom', 'seed': 1}, 1), ({'robot': 'irb140', 'seed': 1}, 6)):
        backend, values = resolve(declare_from(given), given)
        robot = backend.build(values)
        rows = [robot.log_row()]
        for _ in range(3):
            robot.step(None)
            rows.append(robot.log_row())
        backend.save_log(tmp_path / 'log.npz', rows, rate=1000.0, mode='lockstep', payload=values['payload'])
        with np.load(tmp_path / 'log.npz') as data:
            assert np.array_equal(data['t'], [0.0, 1e-3, 2e-3, 3e-3])
            for key in ('q', 'qd', 'q_measured', 'qd_measured', 'effort'):
                assert data[key].shape == ((4,) if n == 1 else (4, n)), key
            assert float(data['rate']) == 1000.0 and str(data['mode']) == 'lockstep'
            if n == 1:
                assert data['payload_lost'].dtype == bool and not data['payload_lost'].any()
                assert data['slip'].shape == (4,) and str(data['payload']) == 'broom'
            else:
                assert list(data['joint_names']) == list(JOINT_NAMES) and str(data['robot']) == 'irb140'
            assert np.array_equal(data['q'][-1], robot.sim.position)


def test_a_parameter_of_the_other_back_end_stops_the_process_with_one_line(launch) -> None:
    """The refusal path as a process: exit code 2, one line on stderr, no run."""
    sim = launch('sim_node', {'robot': 'irb140', 'cable.enabled': True})
    assert sim.wait(timeout=30) == 2
    errors = [line for line in sim.output().splitlines() if not line.startswith('[INFO]')]
    assert errors == ['sim_node: cable.enabled applies to the joint-6 simulator only (robot:=irb140 simulates '
                      'the whole arm)'], sim.output()


@pytest.mark.faults
@pytest.mark.parametrize(('parameters', 'extra', 'message'), [
    ({'efort_limit': 10.0}, (), 'unknown parameter efort_limit (did you mean effort_limit?)'),
    ({'trajectory_log': '/nonexistent_dir/run.npz'}, (), "directory '/nonexistent_dir' does not exist"),
    ({'use_sim_time': True}, (), 'use_sim_time cannot be true'),
    ({}, ('--ros-args', '--params-file', '/nonexistent.yaml'), 'params file /nonexistent.yaml: No such file'),
    ({}, ('--ros-args', '--params-file', 'MALFORMED'), 'not valid YAML at line 3'),
    ({}, ('--ros-args', '--params-file', 'TYPO'), 'unknown parameter watchdog_timout (did you mean watchdog_timeout?)'),
], ids=['typo', 'unwritable-log', 'use-sim-time', 'missing-params-file', 'malformed-yaml', 'typo-in-file'])
def test_bad_start_up_input_is_one_line_and_exit_2(launch, tmp_path, parameters, extra, message) -> None:
    """Refused before the run starts, one line on stderr, exit code 2."""
    from fault_table import record

    files = {'MALFORMED': 'sim_node:\n  ros__parameters: {rate: [\n',
             'TYPO': 'sim_node:\n  ros__parameters:\n    watchdog_timout: 0.2\n'}
    for key, text in files.items():
        (tmp_path / key).write_text(text)
    extra = [str(tmp_path / a) if a in files else a for a in extra]
    if parameters and extra:
        raise AssertionError('one kind of input per case')
    sim = launch('sim_node', parameters, extra_args=extra)
    assert sim.wait(timeout=30) == 2
    errors = [line for line in sim.output().splitlines() if not line.startswith('[INFO]')]
    assert errors == [f'sim_node: {errors[0].removeprefix("sim_node: ")}'] and message in errors[0], sim.output()
    record('parameters', f'sim_node {" ".join(f"{k}:={v}" for k, v in parameters.items()) or " ".join(extra[1:])}'
           .replace(str(tmp_path) + '/', ''), 1, 'exit 2, one line', '-', 'no run started')


def test_integer_literals_are_accepted_for_float_parameters(launch, tmp_path) -> None:
    log = tmp_path / 'run.npz'
    sim = launch('sim_node', {'rate': 500, 'duration': 1, 'hold_positions': [0, 0, 0, 0, 1],
                              'trajectory_log': str(log)})
    assert sim.wait(timeout=30) == 0, sim.output()
    with np.load(log) as data:
        assert float(data['rate']) == 500.0 and len(data['t']) == 501  # 1 s at 500 Hz, plus t = 0


@pytest.mark.faults
def test_use_sim_time_is_refused_at_run_time_and_the_simulation_goes_on(launch, observer) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    sim = launch('sim_node', {})
    wait_for_states(observer, sim)
    response = observer.call(SetParameters, '/sim_node/set_parameters', SetParameters.Request(
        parameters=[Parameter('use_sim_time', value=True).to_parameter_msg()]))
    assert response is not None, '/sim_node/set_parameters did not answer'
    result = response.results[0]
    assert not result.successful and 'use_sim_time cannot be true' in result.reason
    observer.states.clear()
    assert observer.spin_until(lambda: len(observer.states) > 500, 10.0), 'states keep coming'
    from fault_table import record
    record('parameters', 'sim_node use_sim_time:=true at run time', 1, 'refused; states keep coming', '0', '-')


@pytest.mark.faults
def test_two_command_publishers_give_zero_torque_and_an_error(launch, observer) -> None:
    """pd_node holding 1 rad plus a second publisher: the simulator refuses both (zero torque,
    ERROR naming both); with one publisher left its commands apply again."""
    from fault_table import record

    sim = launch('sim_node', {'diagnostics_period': 0.1})
    launch('pd_node', {'reference.position': 1.0, 'gravity_compensation': True})
    wait_for_states(observer, sim, count=100)
    assert observer.spin_until(lambda: any(s.effort[5] != 0.0 for s in observer.states[-50:]), 60.0)

    def conflict_reports() -> list:
        return [d for d in observer.diagnostics if d.level == b'\x02' and 'command publishers' in d.message]

    def naming_both() -> list:
        # a publisher's node name reaches the graph after its endpoint (the first report may say 'a node not
        # discovered yet'); the report names both once discovery has caught up
        return [r for r in conflict_reports() if {'pd_node', 'test_observer'} <= set(
            {kv.key: kv.value for kv in r.values}['command_publishers'].replace('/', ' ').replace(',', ' ').split())]

    second = observer.command_publisher()
    deadline = time.monotonic() + 20.0
    while not naming_both() and time.monotonic() < deadline:
        second.publish(Float64MultiArray(data=[5.0]))
        observer.spin_for(0.01)
    assert conflict_reports(), observer.diagnostics[-3:]
    assert naming_both(), [kv.value for kv in conflict_reports()[-1].values]
    values = {kv.key: kv.value for kv in conflict_reports()[0].values}
    reported_at = round(float(values['sim_time']) * 1e9)
    def after() -> list[float]:
        return [s.effort[5] for s in observer.states if s.stamp_ns > reported_at]

    assert observer.spin_until(lambda: len(after()) > 200, 10.0), len(after())
    assert all(e == 0.0 for e in after()), sorted(set(after()))[:5]
    observer.node.destroy_publisher(second)
    observer.command_pub = None
    observer.states.clear()
    assert observer.spin_until(lambda: any(s.effort[5] != 0.0 for s in observer.states), 60.0), sim.output()
    assert 'every command is refused' in sim.output() and 'its commands apply' in sim.output()
    record('nodes', 'two controllers publishing commands to sim_node', 1,
           'zero torque + ERROR while both; resumes with one', '-', 'effort 0 on every step after detection')
