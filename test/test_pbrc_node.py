"""pbrc_node over DDS: closed-loop tracking with the simulator, and its safety behaviour."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.observer import Observer
from irb_common.qos import REFERENCE_QOS, STREAM_QOS
from irb_control import pbrc_node
from irb_control.cli_experiments import case_parameters
from irb_control.experiments import Case
from irb_control.reference_node import REFERENCE_TOPIC
from irb_model import JOINT_NAMES, load_joint6_params, save_joint6_params
from irb_model.errors import InputError
from irb_model.resources import config_path
from irb_model.robots import load_robot

TABLE_3_2 = load_joint6_params()


# -- parameters, in process: what a start-up or a run-time change is refused with (one line each) -------------------
def _help(capsys, *args: str) -> dict[str, str]:
    """pbrc_node --help ARGS: {parameter: its default as printed}."""
    assert pbrc_node.main(['pbrc_node', '--help', *args]) == 0
    lines = capsys.readouterr().out.split('\nparameters:\n')[1].splitlines()
    return {name.split()[0]: default.split('default ')[1].split('; range')[0]
            for name, default in zip(lines[::2], lines[1::2], strict=True)}


def test_help_lists_the_parameters_of_the_chosen_model(capsys) -> None:
    """--help = joint 6 (one value per gain and limit: the thesis's, k1..ku of Table 3.2); --help robot:=irb140
    (or -p after --ros-args) = that arm (six of each: its description's limits, adaptation and load data); an
    unknown robot: one line, exit 2."""
    joint6 = _help(capsys)
    assert {'joint', 'k1', 'ku'} <= joint6.keys() and not {'adaptation', 'payload.mass'} & joint6.keys()
    assert [joint6[n] for n in ('lambda1', 'lambda2', 'K')] == ['[2.0]', '[1.0]', '[2.0]']  # the thesis's gains
    assert joint6['effort_limit'] == '[150.0]' and joint6['velocity_limit'] == '[6.0]' and joint6['ku'] == repr(
        TABLE_3_2.ku)
    arm = load_robot('irb140')
    for args in (('robot:=irb140',), ('--ros-args', '-p', 'robot:=irb140')):
        table = _help(capsys, *args)
        assert {'adaptation', 'payload.mass', 'payload.inertia'} <= table.keys()
        assert not {'joint', 'k1', 'ku'} & table.keys() and not any(n.startswith('arm.') for n in table)
        assert table['K'] == repr([pbrc_node.ARM_GAINS['K']] * 6) and table['effort_limit'] == repr(
            arm.limits['effort'].tolist())
    assert pbrc_node.main(['pbrc_node', '--help', 'robot:=irb9999']) == 2
    assert capsys.readouterr().err.count('\n') == 1


def test_per_joint_values_one_per_joint_within_the_description() -> None:
    """lambda1, lambda2, K, effort_limit, velocity_limit: n values (n = 1 for joint 6, the arm's joints with a
    robot), a wrong length named with n and the joints; with a robot each limit at most the description's."""
    joint6 = {name: [1.0] for name in pbrc_node.PER_JOINT}
    pbrc_node.check_per_joint(joint6, ('joint_6',))
    with pytest.raises(InputError, match=r'^lambda2 needs 1 value, one per joint \(joint_6\), got 2$'):
        pbrc_node.check_per_joint({**joint6, 'lambda2': [1.0, 1.0]}, ('joint_6',))
    arm = load_robot('irb140')
    bounds = {'effort_limit': arm.limits['effort'], 'velocity_limit': arm.limits['velocity']}
    six = {**{name: [10.0] * 6 for name in ('lambda1', 'lambda2', 'K')}, 'effort_limit': arm.limits['effort'].tolist(),
           'velocity_limit': arm.limits['velocity'].tolist()}
    pbrc_node.check_per_joint(six, arm.joint_names, bounds)
    with pytest.raises(InputError, match=r'^K needs 6 values, one per joint \(joint_1, joint_2, joint_3, joint_4, '
                       r'joint_5, joint_6\), got 1$'):
        pbrc_node.check_per_joint({**six, 'K': [20.0]}, arm.joint_names, bounds)
    above = arm.limits['effort'].tolist()
    above[5] *= 1.01
    with pytest.raises(InputError, match=r"^effort_limit of joint_6 = 6.06 is above the description's 6$"):
        pbrc_node.check_per_joint({**six, 'effort_limit': above}, arm.joint_names, bounds)


def test_model_file_is_recognised_by_what_it_holds(tmp_path, monkeypatch) -> None:
    """joint 6 takes k1..ku (a YAML; a URDF refused naming the mismatch), an arm a URDF (a YAML refused, and a
    URDF under any file name is read as one); a FIFO is refused unopened."""
    import os

    k = tmp_path / 'k.yaml'
    save_joint6_params(TABLE_3_2.replace(k1=0.1), k)
    assert pbrc_node.joint6_model(str(k)) == TABLE_3_2.replace(k1=0.1) and pbrc_node.joint6_model('') == TABLE_3_2
    urdf = tmp_path / 'arm.xml'
    urdf.write_text(load_robot('irb140').urdf())
    with pytest.raises(InputError, match=r"^model_file .*arm.xml holds a URDF \(an arm's model\): joint 6"):
        pbrc_node.joint6_model(str(urdf))
    with pytest.raises(InputError, match=r'^model_file .*k.yaml holds no URDF: robot irb140 takes a URDF'):
        pbrc_node.check_arm_model_file(str(k), 'irb140')
    assert pbrc_node.check_arm_model_file(str(urdf), 'irb140') == str(urdf)
    monkeypatch.chdir(tmp_path)  # a file name without a directory is still a file, not a robot's name
    assert pbrc_node.check_arm_model_file('arm.xml', 'irb140') == os.path.join(os.curdir, 'arm.xml')
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    with pytest.raises(InputError, match='not a regular file'):
        pbrc_node.joint6_model(str(fifo))


class _Overrides:
    def __init__(self, *names: str) -> None:
        self._parameter_overrides = dict.fromkeys(names)


def test_a_parameter_of_the_other_model_is_refused() -> None:
    """Joint 6 refuses the arm's parameters (adaptation: the joint-6 node never adapted; payload.*), an arm
    refuses joint 6's (joint, k1..ku): one line naming them and why."""
    pbrc_node.refuse_other_model(_Overrides('lambda1', 'k1'), '')
    pbrc_node.refuse_other_model(_Overrides('lambda1', 'payload.mass'), 'irb140')
    with pytest.raises(InputError, match=r"^adaptation applies to a robot's arm only \(robot:=NAME"):
        pbrc_node.refuse_other_model(_Overrides('adaptation', 'rho'), '')
    with pytest.raises(InputError, match=r'^joint, k1 apply to the joint-6 controller only \(robot irb140 controls'):
        pbrc_node.refuse_other_model(_Overrides('joint', 'k1', 'K'), 'irb140')


def _accepted(section: dict, robot: str) -> None:
    """Every parameter of a pbrc_node section is one of the chosen model's, in range, one per joint."""
    specs = {spec.name: spec for spec in pbrc_node.help_specs({'robot': robot})}
    assert set(section) <= set(specs), set(section) - set(specs)
    for name, value in section.items():
        assert specs[name].check(value) is None, (name, value)
    values = {**{spec.name: spec.default for spec in specs.values()}, **section}
    arm = load_robot(robot) if robot else None
    pbrc_node.check_per_joint(values, arm.joint_names if arm else (values['joint'],),
                    {'effort_limit': arm.limits['effort'], 'velocity_limit': arm.limits['velocity']} if arm else None)


def test_the_shipped_configs_and_the_experiments_set_the_parameters_of_their_model(tmp_path) -> None:
    for name, robot in (('pbrc_node.yaml', ''), ('pbrc_node_irb140.yaml', 'irb140')):
        section = yaml.safe_load(config_path('irb_control', name).read_text())['pbrc_node']['ros__parameters']
        assert section.get('robot', '') == robot
        _accepted(section, robot)
    for case in (Case('e', 0.5), Case('el5k5', 0.5), Case('eNFC', 0.5), Case('b', 0.5, parameters='+20%',
                                                                              robust=True)):
        nodes, sections = case_parameters(case, TABLE_3_2, tmp_path / 'log.npz', 2, {})
        assert nodes[-1] == 'pbrc_node'
        _accepted(sections['pbrc_node']['ros__parameters'], '')
    assert pbrc_node.JOINT6_LIMITS == {'effort_limit': 150.0, 'velocity_limit': 6.0}


def test_the_refusal_path_exits_2_with_one_line(launch) -> None:
    """The one process smoke test of a refused start-up parameter (the rules themselves are tested above)."""
    process = launch('pbrc_node', {'adaptation': 1.0})
    assert process.wait(timeout=120) == 2, process.output()
    lines = [line for line in process.output().splitlines() if not line.startswith('[INFO]')]
    assert lines == ["pbrc_node: adaptation applies to a robot's arm only (robot:=NAME, e.g. robot:=irb140); "
                     "without robot pbrc_node controls the thesis's joint 6"], process.output()


def closed_loop(compose, tmp_path, name: str, pbrc: dict, omega: float = 0.1, duration: float = 40.0) -> float:
    """sim_node (lockstep) + excitation_node (reference only) + pbrc_node composed; max |q~| after 20 s."""
    log = tmp_path / f'{name}.npz'
    run = compose({'sim_node': {'mode': 'lockstep', 'duration': duration, 'trajectory_log': str(log)},
                   'excitation_node': {'close_loop': False, 'autostart': True, 'omega': omega},
                   'pbrc_node': {'reference_topic': '/excitation/reference', **pbrc}}, name)
    assert run.wait(timeout=240) == 0, run.output()
    with np.load(log) as data:
        t, q = data['t'], data['q']
    error = q - (math.pi / 2) * np.sin(omega * t)
    return float(np.max(np.abs(error[t > 20.0])))


def test_tracking_target_with_exact_parameters_and_robust_term_under_mismatch(compose, tmp_path) -> None:
    # Target of the issue: max |q~| <= 2e-4 rad at 0.1 rad/s after the transient (thesis robot: 2e-3).
    assert closed_loop(compose, tmp_path, 'exact', {}) < 2e-4
    wrong = {'k3': TABLE_3_2.k3 * 0.8, 'ku': TABLE_3_2.ku * 1.2, 'lambda2': [2.0]}
    plain = closed_loop(compose, tmp_path, 'wrong', wrong, omega=0.5, duration=30.0)
    robust = closed_loop(compose, tmp_path, 'robust', {**wrong, 'rho': 2.0}, omega=0.5, duration=30.0)
    assert robust < 0.2 * plain, (robust, plain)


def _state(q: float, qd: float, stamp_ns: int) -> JointState:
    msg = JointState(name=list(JOINT_NAMES), position=[0.0] * 5 + [q], velocity=[0.0] * 5 + [qd],
                     effort=[0.0] * 6)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def test_safety_rejections_stale_inputs_ranges_and_shutdown(launch, ros_context) -> None:
    controller = launch('pbrc_node', {'state_timeout': 0.2})
    observer = Observer(ros_context)
    node = observer.node
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    references = node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    try:
        assert observer.spin_until(lambda: states.get_subscription_count() > 0
                                   and references.get_subscription_count() > 0, 60.0), controller.output()

        def send_state(q: float, qd: float, k: int) -> None:
            states.publish(_state(q, qd, k * 1_000_000))
            observer.spin_for(0.01)

        # the same first state until an answer is heard: pbrc_node's command publisher may match this process's
        # subscription a little after its own subscriptions matched (a volatile answer sent before is lost)
        deadline = time.monotonic() + 10.0
        while not observer.commands and time.monotonic() < deadline:
            send_state(0.1, 0.0, 1)
            observer.spin_until(lambda: observer.commands, 0.2)
        assert observer.commands, controller.output()
        assert observer.commands[-1] == [0.0], 'no reference yet: zero torque'
        hold = JointTrajectory(joint_names=['joint_6'], points=[JointTrajectoryPoint(
            positions=[0.3], velocities=[0.0], accelerations=[0.0])])
        references.publish(hold)  # stamp 0: starts at the latest state's time and is held from then on
        observer.spin_for(0.2)
        for k in range(2, 40):
            send_state(0.1, 0.0, k)
        expected = load_joint6_params()
        # u = Y theta - K r/ku at q = 0.1 below a hold at 0.3 (q~ = -0.2): v = 0.4, a = 0, r = -0.4.
        v, r = 2.0 * 0.2, -2.0 * 0.2
        gravity = expected.g * (expected.k3 * math.sin(0.1) + expected.k4 * math.cos(0.1))
        u = (expected.k1 * 1 + expected.k2 * v + gravity - 2.0 * r) / expected.ku
        assert observer.commands[-1][0] == pytest.approx(u, rel=1e-9)

        bad = JointTrajectory(joint_names=['joint_6'], points=[JointTrajectoryPoint(positions=[0.3, 0.4])])
        references.publish(bad)
        nan_reference = JointTrajectory(joint_names=['joint_6'], points=[JointTrajectoryPoint(positions=[math.nan])])
        references.publish(nan_reference)
        observer.spin_for(0.05)  # shorter than state_timeout (0.2 s): the watchdog must not interfere here
        send_state(0.1, 0.0, 40)
        assert observer.spin_until(lambda: observer.commands[-1][0] == pytest.approx(u, rel=1e-9), 2.0), (
            'bad references leave the last one')
        send_state(math.nan, 0.0, 41)
        assert observer.spin_until(lambda: observer.commands[-1] == [0.0], 2.0), 'a NaN state gets zero torque'
        send_state(0.1, 0.0, 42)
        assert observer.spin_until(lambda: observer.commands[-1][0] != 0.0, 2.0)
        count = len(observer.commands)
        # no states: after state_timeout = 0.2 s the watchdog sends zero
        assert observer.spin_until(lambda: len(observer.commands) > count and observer.commands[-1] == [0.0], 5.0)
        send_state(0.1, 1e300, 43)  # above velocity_limit (6 rad/s), and absurd: the message stays short
        assert observer.spin_until(lambda: observer.commands[-1] == [0.0], 2.0)

        response = observer.call(SetParameters, '/pbrc_node/set_parameters', SetParameters.Request(parameters=[
            Parameter(name='lambda1', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                           double_array_value=[-1.0]))]))
        assert response is not None, '/pbrc_node/set_parameters did not answer'
        assert not response.results[0].successful, 'lambda1 outside its range is refused'

        send_state(0.1, 0.0, 44)
        assert observer.spin_until(lambda: observer.commands[-1][0] != 0.0, 2.0)
        count = len(observer.commands)
        assert controller.stop(signal.SIGINT) == 0
        assert observer.spin_until(lambda: len(observer.commands) > count and observer.commands[-1] == [0.0], 5.0), \
            'explicit zero command at shutdown'
        text = controller.output()
        assert 'rejected reference point with wrong sizes' in text  # (the NaN one falls in the 1 s log throttle)
        assert '|q dot| = 1e+300 rad/s above velocity_limit 6' in text, text
        assert 'Traceback' not in text
    finally:
        observer.close()
    time.sleep(0.1)


def test_a_long_reference_goes_out_in_windows_on_one_time_grid(launch, ros_context) -> None:
    """duration 3600 s: no 360k-point message (3.6 s of blocking); windows of `horizon` s whose points keep
    the grid times j point_period, so sampling equals that of one message."""
    horizon, period, omega = 2.0, 0.01, 0.5
    reference = launch('reference_node', {'duration': 3600.0, 'horizon': horizon, 'point_period': period,
                                          'omega': omega, 'limits.enabled': False})
    observer = Observer(ros_context)
    windows: list[JointTrajectory] = []
    observer.node.create_subscription(JointTrajectory, REFERENCE_TOPIC, windows.append, REFERENCE_QOS)
    states = observer.node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    try:
        # > 1: the observer's own /joint_states subscription counts too
        assert observer.spin_until(lambda: states.get_subscription_count() > 1, 60.0), reference.output()
        for k, stamp in enumerate((0.0, 0.5, 1.0, 1.999, 2.0)):  # windows are due at 0, 1.0, 2.0 s
            states.publish(_state(0.0, 0.0, 7_000_000_000 + round(stamp * 1e9)))
            assert observer.spin_until(lambda k=k: len(windows) >= {0: 1, 1: 1, 2: 2, 3: 2, 4: 3}[k], 5.0)
        observer.spin_for(0.3)
        assert len(windows) == 3, 'one window per horizon/2, none early'
        for k, window in enumerate(windows):
            first, last = max(0.0, k * horizon / 2 - horizon / 4), k * horizon / 2 + horizon
            # Stamped at its first point (a zero stamp would mean "now" to pbrc_node), times relative to it.
            stamp = window.header.stamp.sec + 1e-9 * window.header.stamp.nanosec
            assert stamp == pytest.approx(7.0 + first, abs=1e-9) and stamp > 0
            times = stamp - 7.0 + np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                                            for p in window.points])
            assert times[0] == pytest.approx(first, abs=1e-9) and times[-1] == pytest.approx(last, abs=1e-9)
            assert np.allclose(np.diff(times), period, atol=1e-9)
            positions = np.array([p.positions[0] for p in window.points])
            assert np.allclose(positions, (math.pi / 2) * np.sin(omega * times), atol=1e-12)
    finally:
        observer.close()


def _windowed_run(compose, tmp_path, horizon: float) -> np.ndarray:
    log = tmp_path / f'h{horizon:g}.npz'
    run = compose({'sim_node': {'mode': 'lockstep', 'duration': 6.0, 'trajectory_log': str(log)},
                   'reference_node': {'omega': 0.5, 'duration': 7.0, 'horizon': horizon}, 'pbrc_node': {}},
                  f'h{horizon:g}')
    assert run.wait(timeout=120) == 0, run.output()
    assert 'lockstep stalls 0' in run.output()
    with np.load(log) as data:
        return data['q']


def test_a_windowed_reference_drives_the_loop_exactly_as_one_message(compose, tmp_path) -> None:
    """Closed loop over DDS: a 7 s reference in 2 s windows (4 messages, switching at 1, 2, 3 ... s) gives the
    bit-identical trajectory of the same reference in one message."""
    one, windows = _windowed_run(compose, tmp_path, 60.0), _windowed_run(compose, tmp_path, 2.0)
    assert np.array_equal(one, windows)
    assert np.max(np.abs(one - (math.pi / 2) * np.sin(0.5 * np.arange(len(one)) * 1e-3))[3000:]) < 1e-2
