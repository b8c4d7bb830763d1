"""ident_node's arm push over DDS (separate processes): an identified model is judged against the model the
controller (pbrc_node) holds now before it is written or pushed; forced, it is pushed."""

from __future__ import annotations

import re

import fault_table
import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from test_ident_nodes import _call, _set_parameters
from test_safety_ident import _designed_run

from irb_bags import write_arm_bag
from irb_common.remote_parameters import RemoteParameters
from irb_model.robots import load_robot
from irb_model.urdf import with_dynamics


@pytest.mark.faults
def test_an_arm_model_from_a_log_in_the_wrong_unit_is_not_pushed(launch, ros_context: Context, tmp_path) -> None:
    """The designed IRB 140 excitation (12 s at 125 Hz: the consistent fit for model_out takes 10-20 s) with its
    torque scaled by 0.01 (observed: identified, pushed, pbrc_node dropped joint 2 by 1.63 rad). ident_node reads
    what pbrc_node holds (model_file '': its description, the URDF), finds every joint's predicted torque scaled
    by 0.01 and refuses: success=false naming the joints, model_out not written (no candidate file left), the
    controller's model_file unchanged. With force_apply the same model is written and pushed (pbrc_node's answer
    is its own: its model validation)."""
    arm = load_robot('irb140')
    arm = arm.with_drives(stribeck_static=arm.drives.coulomb.copy())
    urdf = tmp_path / 'irb140.urdf'
    urdf.write_text(with_dynamics(arm.urdf(), arm))
    t, q, _, _, tau = _designed_run(arm, 125.0, 12.0)
    bag = write_arm_bag(tmp_path / 'scaled', t, q, None, 0.01 * tau, arm.joint_names)
    out = tmp_path / 'models' / 'identified.urdf'
    out.parent.mkdir()
    launch('pbrc_node', {'robot': str(urdf)})
    ident = launch('ident_node', {'model': 'arm', 'robot': str(urdf), 'bag_path': str(bag), 'model_out': str(out),
                                  'apply_to': 'pbrc_node'})
    node = rclpy.create_node('test_client', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    reader = RemoteParameters('test_reader', ros_context)
    try:
        response = _call(node, executor, '/ident_node/estimate', timeout=120.0, detail=ident.output)
        assert not response.success, response.message
        lines = response.message.splitlines()
        (line,) = [x for x in lines if x.startswith('acceptance: refused: ')] or [response.message]
        # every joint named with its scale, 0.01 within 5 % (the fit's training error is at most 2.7 % RMS)
        named = dict(re.findall(r'(joint_\d) x ([\d.e+-]+)', line))
        assert set(named) == set(arm.joint_names), line
        assert all(abs(float(v) - 0.01) <= 0.05 * 0.01 for v in named.values()), line
        assert line.endswith(f'previous model: /pbrc_node: the description of {urdf}'), line
        assert 'not published, not written, not applied (force_apply overrides)' in response.message
        assert list(out.parent.iterdir()) == []
        (model_file,) = reader.read('pbrc_node', ['model_file'], 10.0)
        assert model_file.string_value == '', model_file

        _set_parameters(node, executor, 'ident_node', {'force_apply': True})
        response = _call(node, executor, '/ident_node/estimate', timeout=120.0, detail=ident.output)
        assert response.success, response.message
        assert f'wrote the identified model to {out} (FORCED: force_apply is true)' in response.message.splitlines()
        assert list(out.parent.iterdir()) == [out]
        assert 'applying to pbrc_node (see the log for its answer)' in response.message.splitlines()
        # pushed: pbrc_node answers (its own model validation refuses a model of 0.3 kg for a 65 kg arm)
        pushed = str(out.resolve())
        assert ident.wait_for_output(f'the model file {pushed}', timeout=20), ident.output()
    finally:
        reader.close()
        executor.remove_node(node)
        node.destroy_node()
    assert ident.stop() == 0, ident.output()
    fault_table.record('identification', 'ident_node model arm, torque log x 0.01, apply_to pbrc_node', 2,
                       'refused (joints named x 0.01), nothing written, model_file unchanged; forced: written, '
                       'pushed', '-',
                       'every judged joint\'s torque scale within 1/4 .. 4')
