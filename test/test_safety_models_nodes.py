"""Models and load data pushed into running nodes (DDS): pbrc_node refuses every unphysical model_file, model files
that are no regular file or too large, and load data the arm cannot carry, answering at once and keeping the arm
held; sim_node and reference_node refuse them at start with one line (exit 2); and the shared parameter plumbing
turns any exception of a parameter callback into a refusal."""

from __future__ import annotations

import math
import os

import fault_table
import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter as NodeParameter
from test_safety_models import LINK_2_MASS, edited_urdf, inertial_set, unblock_fifo
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import REFERENCE_QOS
from irb_control.reference_node import REFERENCE_TOPIC
from irb_model import JOINT_NAMES
from irb_model.resources import MAX_MODEL_BYTES
from irb_model.robots import load_robot

START = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0])  # joint_2 and joint_3 off the vertical: gravity loads them
# The arm must stay within the bound the suite holds this controller to while tracking (max |q~| < 1e-3 rad in
# the six-joint lockstep test of test_pbrc_node_arm.py); held at rest with the simulator's own model it moves
# only by the handshake's first step. A controller that stops answering lets joint_2 fall (1.63 rad in the probe).
HELD = 1e-3  # rad


def _double(x: float) -> ParameterValue:
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)


def _doubles(values) -> ParameterValue:
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in values])


def _text(x: str) -> ParameterValue:
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(x))


@pytest.mark.faults
def test_bad_models_and_loads_pushed_at_run_time_are_refused_and_the_arm_stays_held(launch, observer,
                                                                                     tmp_path) -> None:
    """sim_node (irb140, lockstep) + pbrc_node (irb140) holding START. Pushed in sequence, each atomically: the
    probe's negative, NaN and 1e9 kg model_files, a FIFO and an oversize file as model_file, load data with a
    negative and a NaN inertia, 1000 kg and a centre of mass at [5, 5, 5] m. Each is refused within 10 s (a FIFO
    had never answered), naming the cause; then a good identified model_file is taken, and a load-data and gain
    change after its file is gone (the model held is used, the file not read again). pbrc_node lives, the
    simulator never stalled (the controller answered every state within its 1 s stall timeout) and the arm stayed
    within HELD of START on every joint the whole run."""
    arm = load_robot('irb140')
    fifo = tmp_path / 'fifo.urdf'
    os.mkfifo(fifo)
    big = tmp_path / 'big.urdf'
    with big.open('wb') as handle:
        handle.truncate(MAX_MODEL_BYTES + 1)
    good = tmp_path / 'identified.urdf'
    good.write_text(arm.urdf())
    files = {case: edited_urdf(tmp_path, f'{case}.urdf', edit) for case, edit in (
        ('negative', inertial_set('link_2', 'mass', value=repr(-LINK_2_MASS))),
        ('nan', inertial_set('link_2', 'mass', value='nan')),
        ('heavy', inertial_set('link_4', 'mass', value='1e9')))}
    bad_inertia = [-0.01, 0.01, 0.01, 0.0, 0.0, 0.0]
    refusals = [  # (what is tried, the change, what the reason must say)
        ('negative-mass model_file', {'model_file': _text(files['negative'])}, 'link_2'),
        ('NaN-mass model_file', {'model_file': _text(files['nan'])}, 'nan'),
        ('1e9 kg model_file', {'model_file': _text(files['heavy'])}, 'total moving mass'),
        ('FIFO model_file', {'model_file': _text(fifo)}, 'not a regular file'),
        ('oversize model_file', {'model_file': _text(big)}, f'{MAX_MODEL_BYTES} bytes'),
        ('negative inertia', {'payload.mass': _double(5.0), 'payload.inertia': _doubles(bad_inertia)},
         'positive semi-definite'),
        ('NaN inertia', {'payload.mass': _double(5.0), 'payload.inertia': _doubles([math.nan] + [0.01] * 5)},
         'finite'),
        ('1000 kg', {'payload.mass': _double(1000.0)}, 'payload.mass'),
        ('com [5, 5, 5] m', {'payload.mass': _double(5.0), 'payload.com': _doubles([5.0] * 3)}, 'centre of mass'),
    ]
    publisher = observer.node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    publisher.publish(JointTrajectory(joint_names=list(JOINT_NAMES), points=[JointTrajectoryPoint(
        positions=START.tolist(), velocities=[0.0] * 6, accelerations=[0.0] * 6,
        time_from_start=Duration(sec=10**6))]))  # latched: held for longer than any lockstep run gets
    log = tmp_path / 'run.npz'
    sim = launch('sim_node', {'robot': 'irb140', 'mode': 'lockstep', 'initial_positions': START.tolist(),
                              'trajectory_log': str(log), 'tf_rate': 0.0})
    controller = launch('pbrc_node', {'robot': 'irb140'})
    assert observer.spin_until(lambda: len(observer.states) > 100, 60.0), sim.output() + controller.output()

    def change(values: dict) -> tuple[bool, str]:
        response = observer.call(SetParametersAtomically, '/pbrc_node/set_parameters_atomically',
                                 SetParametersAtomically.Request(parameters=[Parameter(name=k, value=v)
                                                                             for k, v in values.items()]))
        assert response is not None, f'no answer to {values}: {controller.output()}'
        return response.result.successful, response.result.reason

    try:
        for case, values, said in refusals:
            successful, reason = change(values)
            assert not successful and said in reason and '\n' not in reason, (case, reason)
    finally:
        unblock_fifo(fifo)  # a node still blocked in open() (before the fix) gets its end of file
    assert change({'model_file': _text(good)}) == (True, ''), controller.output()
    good.unlink()  # a load-data or gain change uses the model held: the file is not read again
    assert change({'payload.mass': _double(0.0), 'K': _doubles([20.0] * 6)}) == (True, ''), controller.output()
    steps = len(observer.states)
    assert observer.spin_until(lambda: len(observer.states) > steps + 100, 30.0), sim.output()
    assert controller.running(), controller.output()
    assert sim.stop() == 0 and controller.stop() == 0, sim.output() + controller.output()
    assert 'lockstep stalls 0' in sim.output() and 'Traceback' not in controller.output(), sim.output()
    with np.load(log) as data:
        q = data['q']
    moved = np.abs(q - START).max(axis=0)
    assert np.all(moved <= HELD), moved
    fault_table.record('models', 'pbrc_node model_file: negative/NaN/1e9 kg mass, FIFO, oversize; payload.*: '
                       'negative/NaN inertia, 1000 kg, com [5, 5, 5] m (lockstep, arm held)', len(refusals),
                       'each refused at once naming the cause; node lives; good model taken after',
                       f'arm moved {moved.max():.1e} rad', f'<= {HELD:g} rad, 0 stalls')


@pytest.mark.faults
def test_models_and_load_data_refused_at_start_with_one_line(launch, tmp_path) -> None:
    """sim_node robot:=FIFO (it had hung at start and outlived SIGINT and SIGTERM) and reference_node with 1000 kg
    of load data on an IRB 140 exit 2 with one line. Both are started together; 60 s bounds a start-up that
    reads nothing it could wait on."""
    fifo = tmp_path / 'robot.urdf'
    os.mkfifo(fifo)
    runs = {'sim_node robot:=FIFO': (launch('sim_node', {'robot': str(fifo)}), 'not a regular file'),
            'reference_node payload.mass 1000 kg': (launch('reference_node', {
                'robot': 'irb140', 'trajectory': 'hold', 'payload.mass': 1000.0}), 'payload.mass')}
    for case, (run, said) in runs.items():
        assert run.wait(timeout=60) == 2, (case, run.output())
        lines = [line for line in run.output().splitlines() if line.strip()]
        assert len(lines) == 1 and said in lines[0] and 'Traceback' not in run.output(), (case, run.output())
    fault_table.record('models', 'sim_node robot:=FIFO; reference_node 1000 kg load data on an IRB 140',
                       len(runs), 'exit 2, one line', '-', 'refused before the node runs')


def test_an_exception_in_a_parameter_callback_refuses_the_change(ros_context) -> None:
    """declare_parameters: a callback that raises something other than ValueError (Pinocchio raises RuntimeError
    for a negative inertia) refuses the change with the exception's type and first line; the node goes on and
    takes the next good change."""
    node = rclpy.create_node('callback_probe', context=ros_context)
    accepted = []

    def on_change(changes: dict) -> None:
        if changes['gain'] < 0.0:
            raise RuntimeError('The 3d inertia should be positive.\nsecond line')
        accepted.append(changes['gain'])

    try:
        declare_parameters(node, [ParamSpec('gain', 1.0, 'a gain', '', -10.0, 10.0, read_only=False)], on_change)
        refused = node.set_parameters([NodeParameter('gain', value=-1.0)])[0]
        assert not refused.successful and refused.reason == 'RuntimeError: The 3d inertia should be positive.'
        assert node.get_parameter('gain').value == 1.0
        assert node.set_parameters([NodeParameter('gain', value=2.0)])[0].successful and accepted == [2.0]
    finally:
        node.destroy_node()
