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


def test_arm_model_without_a_robot_is_refused_at_start_up(launch) -> None:
    ident = launch('ident_node', {'model': 'arm'})
    assert ident.wait(timeout=60) == 2, ident.output()
    lines = [line for line in ident.output().splitlines() if not line.startswith('[INFO]')]
    assert lines == ['ident_node: model arm needs robot (a robot name of irb-robot list or a URDF path)'], lines
