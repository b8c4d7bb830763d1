"""ident_node with model arm over DDS in separate processes: ~/estimate on an arm bag (the table, the published
base parameters, the identified URDF, its path pushed to a controller's model_file), a resting arm refused, and
model arm without a robot refused at start-up."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from std_msgs.msg import Float64MultiArray
from test_arm_identify import _simulate, irb140  # noqa: F401  (irb140: the module fixture, the arm without Stribeck)
from test_ident_nodes import _call, _set_parameters

from irb_bags import write_arm_bag
from irb_model.regressor import BaseParameters, StandardModel, random_states
from irb_model.robots import load_robot
from irb_model.urdf import with_dynamics

SAMPLES, STRIDE = 12000, 8  # the first 12 s of the 1 kHz simulation at 125 Hz: the consistent fit takes 10-20 s


@pytest.fixture(scope='module')
def arm_files(tmp_path_factory, irb140):  # noqa: F811
    """The IRB 140's URDF (with its dynamics, no Stribeck), a moving bag and a resting one."""
    folder = tmp_path_factory.mktemp('arm')
    urdf = folder / 'irb140.urdf'
    urdf.write_text(with_dynamics(irb140.urdf(), irb140))
    t, q, tau = (a[:SAMPLES:STRIDE] for a in _simulate(irb140))
    moving = write_arm_bag(folder / 'moving', t, q, None, tau, irb140.joint_names)
    resting = write_arm_bag(folder / 'resting', t, np.repeat(q[:1], len(t), axis=0), None,
                            np.repeat(tau[:1], len(t), axis=0), irb140.joint_names)
    return urdf, moving, resting


def test_arm_estimate_writes_publishes_and_pushes_the_model(launch, ros_context: Context, arm_files, irb140,  # noqa: F811
                                                           tmp_path) -> None:
    """~/estimate (model arm, consistent, 30 % held out): success, the per-joint table and the verdict in the
    answer, the 58 base parameters published under their names, model_out written and readable by load_robot with
    the arm's dynamics, its path pushed to apply_to's model_file; then a resting bag: success=false with the
    reason, nothing written."""
    urdf, moving, resting = arm_files
    node = rclpy.create_node('arm_controller', context=ros_context)  # stands in for pbrc_node robot:=...
    node.declare_parameter('model_file', '')
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    published: list[Float64MultiArray] = []
    node.create_subscription(Float64MultiArray, '/ident_node/estimate', published.append, 10)
    out = tmp_path / 'identified.urdf'
    pushed = str(out.resolve())
    ident = launch('ident_node', {'model': 'arm', 'robot': str(urdf), 'bag_path': str(moving),
                                  'model_out': str(out), 'apply_to': 'arm_controller'})
    try:
        response = _call(node, executor, '/ident_node/estimate', timeout=120.0, detail=ident.output)
        assert response.success, response.message
        lines = response.message.splitlines()
        assert lines[0].startswith(f'{moving}: irb140: 58 base parameters, estimator consistent')
        assert 'cond ' in lines[0] and 'torque lag ' in lines[0]
        assert '| run | band [Hz] | rate [Hz] | ' + ' | '.join(irb140.joint_names) + ' |' in lines
        assert any(line.startswith('| held out |') for line in lines), response.message
        assert any(line.startswith('acceptance: accepted (cond ') for line in lines), response.message
        assert f'wrote the identified model to {out}' in lines
        deadline = time.monotonic() + 10
        while (not published or node.get_parameter('model_file').value != pushed) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        names = BaseParameters.of(StandardModel(irb140)).names
        assert len(published) == 1 and published[0].layout.dim[0].label.split(',') == list(names)
        assert len(published[0].data) == len(names) == 58
        assert node.get_parameter('model_file').value == pushed, ident.output()
        assert ident.wait_for_output(f'applied the model file {pushed} to arm_controller', timeout=10), ident.output()
        identified = load_robot(str(out))
        for state in zip(*random_states(irb140, 5, seed=9), strict=True):
            truth = irb140.inverse_dynamics(*state)
            assert np.allclose(identified.inverse_dynamics(*state), truth, rtol=0.02, atol=0.02 * np.abs(truth).max())

        refused = tmp_path / 'resting.urdf'
        _set_parameters(node, executor, 'ident_node', {'bag_path': str(resting), 'model_out': str(refused)})
        response = _call(node, executor, '/ident_node/estimate', timeout=60.0, detail=ident.output)
        assert not response.success and response.message.startswith('identification failed: ')
        assert 'did not move' in response.message, response.message
        assert not refused.exists()
    finally:
        executor.remove_node(node)
        node.destroy_node()
    assert ident.stop() == 0, ident.output()


def test_payload_estimate_pushes_the_load_data_to_the_controller(launch, ros_context: Context, tmp_path,
                                                               irb140) -> None:  # noqa: F811
    """~/estimate_payload on 10 s of the designed excitation carrying a 5 kg part, `robot` the arm's URDF without it:
    accepted (mass and centre of mass known to 2 % and 5 mm), published on ~/payload, and pbrc_node (robot irb140)
    holds the load data afterwards: mass within 2 %, centre of mass within 5 mm. Then a run without a part:
    success=false naming why, nothing published, pbrc_node's load data unchanged."""
    from test_payload import NOISE, SECONDS, _box

    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_model.arm import LoadData
    from irb_model.resources import config_path
    from irb_sim.logs import realistic_log

    load = LoadData(5.0, (0.0, 0.0, 0.05), _box(5.0, (0.1, 0.1, 0.1)))
    motion = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), irb140).sample
    bags = {}
    for name, arm in (('with-part', irb140.with_payload(load)), ('without', irb140)):
        log = realistic_log(arm, motion, SECONDS, NOISE, seed=2)
        bags[name] = write_arm_bag(tmp_path / name, log.t, log.q, None, log.tau, irb140.joint_names)
    urdf = tmp_path / 'irb140.urdf'
    urdf.write_text(with_dynamics(irb140.urdf(), irb140))
    controller = launch('pbrc_node', {'robot': 'irb140', 'state_timeout': 5.0})
    ident = launch('ident_node', {'robot': str(urdf), 'bag_path': str(bags['with-part']), 'apply_to': 'pbrc_node'})
    node = rclpy.create_node('payload_client', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    published: list[Float64MultiArray] = []
    node.create_subscription(Float64MultiArray, '/ident_node/payload', published.append, 10)

    def load_data() -> tuple[float, np.ndarray]:
        from rcl_interfaces.srv import GetParameters

        from irb_common.services import call_service, executor_spin
        client = node.create_client(GetParameters, '/pbrc_node/get_parameters')
        response = call_service(client, GetParameters.Request(names=['payload.mass', 'payload.com']),
                                executor_spin(executor), 30.0)
        node.destroy_client(client)
        assert response is not None, controller.output()
        return response.values[0].double_value, np.array(response.values[1].double_array_value)

    try:
        assert load_data()[0] == 0.0
        response = _call(node, executor, '/ident_node/estimate_payload', timeout=60.0, detail=ident.output)
        assert response.success, response.message
        assert 'payload at flange: mass' in response.message and 'acceptance: accepted' in response.message
        deadline = time.monotonic() + 15
        while (not published or abs(load_data()[0] - load.mass) > 0.02 * load.mass) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        mass, com = load_data()
        assert abs(mass - load.mass) <= 0.02 * load.mass, (mass, ident.output(), controller.output())
        assert np.all(np.abs(com - load.com) <= 5e-3), com
        labels = published[0].layout.dim[0].label.split(',')
        assert labels[:4] == ['mass', 'com_x', 'com_y', 'com_z'] and published[0].data[0] == pytest.approx(mass)

        _set_parameters(node, executor, 'ident_node', {'bag_path': str(bags['without'])})
        response = _call(node, executor, '/ident_node/estimate_payload', timeout=60.0, detail=ident.output)
        assert not response.success and 'not above 5 standard deviations' in response.message, response.message
        time.sleep(0.5)  # an (erroneous) asynchronous push would land within this
        assert load_data()[0] == pytest.approx(mass) and len(published) == 1
    finally:
        executor.remove_node(node)
        node.destroy_node()
    assert ident.stop() == 0, ident.output()
    assert controller.stop() == 0, controller.output()


def test_online_arm_window_is_judged_written_and_pushed(launch, ros_context: Context, arm_files, irb140,  # noqa: F811
                                                       tmp_path) -> None:
    """model arm online: ~/start, 24 s of the designed excitation streamed on /joint_states at 250 Hz (an EGM
    driver's rate; stamps from the log, published faster than real time), the window's estimate on
    ~/online_estimate (the 58 base parameters, their standard deviations, rows, cond); then ~/estimate with
    estimate_from live judges that window, writes model_out and pushes it to apply_to's model_file, and the model
    predicts the arm's torque within 2 % on random states, as the bag route's does."""
    from sensor_msgs.msg import JointState

    from irb_common.qos import STREAM_QOS
    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_model.resources import config_path
    from irb_sim.logs import LogOptions, realistic_log

    urdf = arm_files[0]
    motion = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), irb140).sample
    log = realistic_log(irb140, motion, 24.0, LogOptions(rate=250.0, position_noise=2e-5, torque_noise=0.05), seed=3)
    out = tmp_path / 'online.urdf'
    node = rclpy.create_node('arm_controller', context=ros_context)
    node.declare_parameter('model_file', '')
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    online: list[Float64MultiArray] = []
    node.create_subscription(Float64MultiArray, '/ident_node/online_estimate', online.append, 10)
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    ident = launch('ident_node', {'model': 'arm', 'robot': str(urdf), 'estimate_from': 'live', 'model_out': str(out),
                                  'apply_to': 'arm_controller', 'online.window': 30.0})
    try:
        assert _call(node, executor, '/ident_node/start', detail=ident.output).success
        for k in range(len(log.t)):
            msg = JointState(name=list(irb140.joint_names), position=log.q[k].tolist(), effort=log.tau[k].tolist())
            sec, nanosec = divmod(int(round(log.t[k] * 1e9)), 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + sec, nanosec
            states.publish(msg)
            if k % 10 == 0:
                executor.spin_once(timeout_sec=0.002)
        rows, settled = -1.0, time.monotonic()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (rows <= 0 or time.monotonic() - settled < 2.0):
            executor.spin_once(timeout_sec=0.05)
            if online and online[-1].data[-2] != rows:
                rows, settled = online[-1].data[-2], time.monotonic()
        assert rows > 0, ident.output()
        names = list(BaseParameters.of(StandardModel(irb140)).names)
        labels = online[-1].layout.dim[0].label.split(',')
        assert labels == [*names, *(f'{n}.std' for n in names), 'rows', 'cond']
        response = _call(node, executor, '/ident_node/estimate', timeout=120.0, detail=ident.output)
        assert response.success, response.message
        assert response.message.startswith('/joint_states (the online window): irb140: 58 base parameters')
        assert any(line.startswith('acceptance: accepted (cond ') for line in response.message.splitlines())
        deadline = time.monotonic() + 10
        while node.get_parameter('model_file').value != str(out.resolve()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert node.get_parameter('model_file').value == str(out.resolve()), ident.output()
        identified = load_robot(str(out))
        for state in zip(*random_states(irb140, 5, seed=9), strict=True):
            truth = irb140.inverse_dynamics(*state)
            assert np.allclose(identified.inverse_dynamics(*state), truth, rtol=0.02, atol=0.02 * np.abs(truth).max())
    finally:
        executor.remove_node(node)
        node.destroy_node()
    assert ident.stop() == 0, ident.output()


def test_arm_model_without_a_robot_is_refused_at_start_up(launch) -> None:
    ident = launch('ident_node', {'model': 'arm'})
    assert ident.wait(timeout=60) == 2, ident.output()
    lines = [line for line in ident.output().splitlines() if not line.startswith('[INFO]')]
    assert lines == ['ident_node: model arm needs robot (a robot name of irb-robot list or a URDF path)'], lines
