"""irb-excite / irb-identify end to end, and ident_node + excitation_node over DDS in separate processes."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rclpy
from fault_table import record
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from irb_common.services import call_service, executor_spin
from irb_ident.thesis.identify import JointSignals, identify
from irb_model.params import PARAMETER_NAMES, load_joint6_params

BIN = Path(sys.executable).parent
CONFIG = Path(__file__).resolve().parent.parent / 'src' / 'irb_control' / 'config'
TABLE_3_2 = load_joint6_params()


@pytest.fixture(scope='module')
def run_cli(run_process) -> Callable[..., subprocess.CompletedProcess]:
    """run_cli('irb-excite', ARG...): one of the venv's commands in a process, its output captured."""
    return lambda *args: run_process([str(BIN / args[0]), *args[1:]], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope='module')
def fourier_bag(tmp_path_factory, run_cli) -> Path:
    bag = tmp_path_factory.mktemp('bags') / 'fourier'
    result = run_cli('irb-excite', '--excitation', 'fourier', '--duration', '20', '--seed', '5', '--cable',
                     '--position-noise', '1e-4', '--velocity-noise', '1e-2', '--out', str(bag))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(bag)
    return bag


def test_cli_replicates_the_thesis_two_command_workflow(tmp_path, run_cli) -> None:
    bag = tmp_path / 'sine'
    assert run_cli('irb-excite', '--duration', '20', '--seed', '1', '--out', str(bag)).returncode == 0
    out = tmp_path / 'params.yaml'
    result = run_cli('irb-identify', str(bag), '--json', '--out', str(out), '--report', str(tmp_path / 'report'))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    for key in ('theta1', 'theta2', 'sigma2', 'cond', 'std', 'n_samples', 'warnings'):
        assert key in report
    for name in PARAMETER_NAMES:  # noise-free thesis sine: within the thesis's 0.25 %
        assert report['theta2'][name] == pytest.approx(getattr(TABLE_3_2, name), rel=0.25e-2)
    assert load_joint6_params(out).as_tuple() == pytest.approx(tuple(report['theta2'][n] for n in PARAMETER_NAMES))
    assert {p.name for p in (tmp_path / 'report').iterdir()} >= {
        'spectrum.png', 'verification_theta1.png', 'verification_theta2.png', 'friction_gravity.png', 'summary.md'}
    table = run_cli('irb-identify', str(bag), '--segment', '1000:15000')
    assert table.returncode == 0 and 'persistently exciting' in table.stdout and 'theta1' in table.stdout


@pytest.mark.parametrize('make_bad', [
    lambda d: d / 'missing',
    lambda d: (d / 'empty').mkdir() or d / 'empty',
    lambda d: ((d / 'junk').mkdir(), (d / 'junk' / 'metadata.yaml').write_text('rosbag2_bagfile_information: [')
               )[0] or d / 'junk',
], ids=['missing', 'empty-dir', 'corrupt-metadata'])
def test_cli_errors_are_one_line(tmp_path, make_bad, run_cli) -> None:
    result = run_cli('irb-identify', str(make_bad(tmp_path)))
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if not line.startswith('  ')]  # not progress lines
    assert 'Traceback' not in result.stderr and len(errors) == 1 and errors[0].startswith('irb-identify: ')
    assert run_cli('irb-excite', '--duration', '-1').returncode == 2


def _call(node, executor, service: str, timeout: float = 60.0, detail=lambda: '') -> Trigger.Response:
    """The answer of a Trigger service; ~/start and ~/stop are idempotent, so their request is sent again while
    unanswered (a response lost to discovery, irb_common.services); ~/estimate is sent once."""
    client = node.create_client(Trigger, service)
    idempotent = service.endswith(('/start', '/stop'))
    response = call_service(client, Trigger.Request(), executor_spin(executor), timeout,
                            resend_after=2.0 if idempotent else None)
    assert response is not None, f'{service} did not answer: {detail()}'
    node.destroy_client(client)
    return response


@pytest.mark.faults
def test_estimate_service_refuses_an_implausible_estimate_then_applies_it_when_forced(
        launch, ros_context: Context, fourier_bag, run_cli) -> None:
    """The cable tube biases k1 about 5x (see test_identify): against pd_node's Table 3.2 that is a change far
    above the policy's 50 %, so the estimate is refused, not published, not applied; forced, it is applied."""
    cli = json.loads(run_cli('irb-identify', str(fourier_bag), '--json').stdout)
    controller = launch('pd_node', {'gravity_compensation': True})
    ident = launch('ident_node', {'bag_path': str(fourier_bag), 'apply_to': 'pd_node'})
    node = rclpy.create_node('test_client', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    published: list[list[float]] = []
    node.create_subscription(Float64MultiArray, '/ident_node/estimate', lambda m: published.append(list(m.data)), 10)
    try:
        refused = _call(node, executor, '/ident_node/estimate', detail=ident.output)
        assert not refused.success and 'implausible against the previous model: k1 0.088 ->' in refused.message
        assert 'not published, not applied' in refused.message
        assert _get_parameters(node, executor, 'pd_node', list(PARAMETER_NAMES)) == pytest.approx(
            list(TABLE_3_2.as_tuple()), rel=1e-12)
        _set_parameters(node, executor, 'ident_node', {'force_apply': True})
        response = _call(node, executor, '/ident_node/estimate', detail=ident.output)
        assert response.success and 'FORCED' in response.message, response.message
        deadline = time.monotonic() + 10
        while not published and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert len(published) == 1, 'the refused estimate must not have been published'
        assert published[-1] == pytest.approx([cli['theta2'][n] for n in PARAMETER_NAMES], rel=1e-12)
        assert 'applying to pd_node' in response.message
        assert ident.wait_for_output('applied the estimate to pd_node', timeout=10), ident.output()
        values = _get_parameters(node, executor, 'pd_node', list(PARAMETER_NAMES))
        assert values == pytest.approx([cli['theta2'][n] for n in PARAMETER_NAMES], rel=1e-12)
        record('estimates', 'cable-biased estimate (k1 5x) -> ident_node, apply_to pd_node', 2,
               'refused (implausible), not published; applied only with force_apply', '-', 'pd_node unchanged')
    finally:
        executor.remove_node(node)
        node.destroy_node()
    controller.stop()


@pytest.mark.faults
def test_a_resting_record_never_reaches_a_running_controller(launch, ros_context: Context, tmp_path) -> None:
    """A recording of a resting joint (cond = inf) must not change pbrc_node's parameters."""

    from irb_bags import write_run_bag

    t = np.arange(5000) * 1e-3
    rng = np.random.default_rng(8)
    bags = tmp_path / 'bags'
    write_run_bag(bags / 'resting', t, 1e-4 * rng.standard_normal(len(t)), 1e-2 * rng.standard_normal(len(t)),
                  np.full_like(t, 0.05))
    controller = launch('pbrc_node', extra_args=['--ros-args', '--params-file', str(CONFIG / 'pbrc_node.yaml')])
    ident = launch('ident_node', {'bags_root': str(bags), 'apply_to': 'pbrc_node'})
    node = rclpy.create_node('test_client', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    try:
        before = _get_parameters(node, executor, 'pbrc_node', list(PARAMETER_NAMES))
        response = _call(node, executor, '/ident_node/estimate', detail=ident.output)
        assert not response.success and 'not persistently exciting: regressor condition' in response.message
        time.sleep(0.5)  # an (erroneous) asynchronous push would land within this
        assert _get_parameters(node, executor, 'pbrc_node', list(PARAMETER_NAMES)) == before
    finally:
        executor.remove_node(node)
        node.destroy_node()
    controller.stop()
    assert 'applied the estimate' not in ident.output()
    record('estimates', 'resting-joint bag -> ident_node ~/estimate, apply_to pbrc_node', 1,
           'success=false (not persistently exciting); pbrc_node unchanged', '-', 'no parameter changed')


def _set_parameters(node, executor, target: str, values: dict) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    client = node.create_client(SetParameters, f'/{target}/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    response = call_service(client, request, executor_spin(executor), 30.0)
    node.destroy_client(client)
    assert response is not None, f'/{target}/set_parameters did not answer in 30 s'
    assert all(result.successful for result in response.results), response.results


def _get_parameters(node, executor, target: str, names: list[str]) -> list[float]:
    from rcl_interfaces.srv import GetParameters

    client = node.create_client(GetParameters, f'/{target}/get_parameters')
    response = call_service(client, GetParameters.Request(names=names), executor_spin(executor), 30.0)
    node.destroy_client(client)
    assert response is not None, f'/{target}/get_parameters did not answer in 30 s'
    return [value.double_value for value in response.values]


def test_online_rls_over_dds_converges_to_the_offline_estimate(launch, ros_context: Context, tmp_path) -> None:
    log = tmp_path / 'run.npz'
    sim = launch('sim_node', {'mode': 'lockstep', 'duration': 20.0, 'seed': 2, 'trajectory_log': str(log),
                              'noise.position_std': 1e-4, 'noise.velocity_std': 1e-2, 'lockstep_stall_timeout': 5.0})
    ident = launch('ident_node', {'publish_period': 0.05})
    node = rclpy.create_node('test_client', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    online: list[list[float]] = []
    node.create_subscription(Float64MultiArray, '/ident_node/online_estimate', lambda m: online.append(list(m.data)),
                             10)
    try:
        assert _call(node, executor, '/ident_node/start').success
        excitation = launch('excitation_node', {'excitation': 'fourier', 'autostart': True})
        assert sim.wait(timeout=180) == 0, sim.output()
        # ident_node has taken every state once two estimates in a row count the same samples (it may still be
        # working through its queue when the simulator ends)
        deadline = time.monotonic() + 30
        count = len(online)
        while time.monotonic() < deadline and not (len(online) >= count + 2 and online[-1][6] == online[-2][6]):
            executor.spin_once(timeout_sec=0.05)
        assert len(online) >= count + 2 and online[-1][6] == online[-2][6], online[-3:]
        stopped = _call(node, executor, '/ident_node/stop')
        assert stopped.success
    finally:
        executor.remove_node(node)
        node.destroy_node()
    excitation.stop()
    assert 'lockstep stalls 0' in sim.output()
    estimate = online[-1]
    samples = int(estimate[6])
    # ident_node sees every state from the moment its subscription matched, then all of them ('gap' would say
    # not). Discovery between fresh processes can take seconds here (3 s seen on a cold CI run), so the first
    # states may be missed; the comparison below uses exactly the samples it saw, and most of the run must be.
    with np.load(log) as data:
        total = len(data['t']) - 1
        assert total / 2 < samples <= total
        signals = JointSignals.from_record(data['t'], data['q_measured'], data['qd_measured'], data['effort'],
                                           segment=(total - samples, None))
    offline = identify(signals, with_theta2=False, bounded=False, verification=False)
    assert len(signals.t) == samples
    # Recursive least squares with forgetting 1 is batch least squares plus the prior theta^T P0^-1 theta
    # (P0 = 1e6 I), negligible next to Phi^T Phi: agreement to about 1e-5 relative (test_identify), so 1e-4.
    assert estimate[:5] == pytest.approx(list(offline.theta1.as_tuple()), rel=1e-4, abs=1e-6)
    assert 'gap' not in ident.output()


@pytest.mark.faults
def test_cli_on_a_resting_joint_and_on_a_bag_without_joint_states(tmp_path, run_cli) -> None:
    from irb_bags import COMMANDS, TOPICS, BagWriter, float64_array_cdr, write_run_bag

    t = np.arange(5000) * 1e-3
    resting = write_run_bag(tmp_path / 'resting', t, np.full_like(t, 0.2), np.zeros_like(t), np.full_like(t, 5.0))
    result = run_cli('irb-identify', str(resting))
    assert result.returncode == 0 and 'not persistently exciting' in result.stdout, result.stdout + result.stderr
    out = tmp_path / 'p.yaml'
    refused = run_cli('irb-identify', str(resting), '--out', str(out))  # never written
    assert refused.returncode == 3 and not out.exists(), refused.stdout + refused.stderr
    assert 'not written' in refused.stderr and 'not persistently exciting' in refused.stderr
    forced = run_cli('irb-identify', str(resting), '--out', str(out), '--force')
    assert forced.returncode == 0 and out.exists() and 'FORCED' in out.read_text()
    record('estimates', 'irb-identify --out on a resting-joint bag', 2, 'exit 3, nothing written; --force writes',
           '-', 'no file without --force')
    with BagWriter(tmp_path / 'commands-only') as writer:
        writer.add_topic(COMMANDS, TOPICS[COMMANDS])
        for k in range(100):
            writer.write(COMMANDS, k * 1_000_000, float64_array_cdr([1.0]))
    result = run_cli('irb-identify', str(tmp_path / 'commands-only'))
    errors = [line for line in result.stderr.splitlines() if not line.startswith('  ')]
    assert result.returncode == 2 and len(errors) == 1 and '/joint_states' in errors[0], result.stderr


@pytest.mark.faults
def test_cli_on_a_bag_holding_two_runs(tmp_path, fourier_bag, run_cli) -> None:
    """sim_node restarted during a recording (stamps go back to 0). irb-identify reads the longest
    run and says so; --run picks one, --segment counts within it."""
    from irb_bags import JOINT_STATES, TOPICS, BagWriter, joint_state_cdr, read_joint_run
    from irb_model import JOINT_NAMES

    excitation = read_joint_run(fourier_bag)
    stamps = [np.arange(3000) * 1_000_000, np.round(excitation.t * 1e9).astype(np.int64)]
    stamps[1] -= stamps[1][0]
    runs = [(np.full(3000, 0.2), np.zeros(3000), np.full(3000, 5.0)), (excitation.q, excitation.qd, excitation.u)]
    bag = tmp_path / 'two-runs'
    with BagWriter(bag) as writer:
        writer.add_topic(JOINT_STATES, TOPICS[JOINT_STATES])
        log_ns = 0
        for stamp, (q, qd, u) in zip(stamps, runs, strict=True):
            for k, (s, a, b, c) in enumerate(zip(stamp.tolist(), q.tolist(), qd.tolist(), u.tolist(), strict=True)):
                writer.write(JOINT_STATES, log_ns + k, joint_state_cdr(s, JOINT_NAMES, [0.0] * 5 + [a],
                                                                       [0.0] * 5 + [b], [0.0] * 5 + [c]))
            log_ns += 10**10
    out = tmp_path / 'p.yaml'
    longest = run_cli('irb-identify', str(bag), '--json', '--out', str(out))
    assert longest.returncode == 0 and 'holds 2 runs' in longest.stderr, longest.stderr
    reference = json.loads(run_cli('irb-identify', str(fourier_bag), '--json').stdout)
    assert json.loads(longest.stdout)['theta2'] == pytest.approx(reference['theta2'], rel=1e-12)
    resting = run_cli('irb-identify', str(bag), '--run', '0', '--segment', '100:2900', '--out', str(out))
    assert resting.returncode == 3 and 'not persistently exciting' in resting.stderr, resting.stderr
    record('bags', 'irb-identify on a bag holding two runs (--run, --segment within it)', 2,
           'longest run read with a warning; run 0 selectable', '0', '-')
