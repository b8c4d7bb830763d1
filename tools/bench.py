"""make bench: speed of the simulator and of identification, measured side by side in one run, as ratios.

1. The plant integrator alone (irb_model.PlantSimulator, RK4 at 1 kHz) as a multiple of real time.
2. Lockstep simulation over DDS (sim_node + pd_node, two processes or composed in one) as a multiple of real
   time, next to the middleware floor: a bare ping-pong of the same messages.
3. Identification of a 100 s, 1 kHz bag end to end (read, regression, theta1, theta2, bounded LS,
   verification) against the floor of reading that bag plus one numpy least-squares solve on its regressor.
4. pbrc_node's handling of one state in process (its callback fed messages directly) against 100 us, then its
   closed-loop latency at 1 kHz in real time over DDS (tools/latency.py plays the robot): joint 6 and the IRB
   140's six-joint controller, side by side, beside the floor: the bare two-process ping-pong round trip.
5. The whole arm: the IRB 140 plant alone (RK4, every effect on), lockstep sim_node + pd_node's
   six-joint PD + gravity composed in one process, and microseconds per call of the model's inverse dynamics
   and regressor beside bare Pinocchio calls on the same model.
6. The EGM driver: egm_driver_node answering irb-fake-egm at 250 Hz over UDP for the latency run's
   duration: the driver's answer time (EgmRobot received -> EgmSensor sent) p50 / p99 and the answers the
   controller got later than one cycle, beside the floor: a bare Python UDP loop answering the same fake.
7. Bags: read_arm_run of 45000 six-joint messages against mcap's own reader iterating the same file's records
   without decoding them (read_arm_run decodes from byte templates: below 1 means faster than that), and
   `irb-bag import` of the real TX40 run (data/tx40, 45000 samples) against numpy reading its two CSV files;
   recorder_node's per-message gap check against the 1 ms it has at 1 kHz.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from irb_common.processes import NodeProcess, find_executable
from irb_model import (
    JOINT_NAMES,
    CableTubeOptions,
    Joint6SimConfig,
    MeasurementOptions,
    build_joint6_simulator,
    load_joint6_params,
)

PLANT_TARGET = 200.0
ARM_IDENTIFICATION_TARGET = 3.0  # x the floor
ARM_PLANT_TARGET = 100.0
ARM_LOCKSTEP_TARGET = 12.0
LOCKSTEP_TARGET = 10.0
IDENTIFICATION_TARGET = 3.0
LATENCY_P99_TARGET = 0.5  # ms (issue target)
LATENCY_LOST_TARGET = 0.1  # % of cycles without an answer inside the period (issue target)


def bench_plant(steps: int) -> list[tuple[str, float]]:
    theta = load_joint6_params()
    configs = {
        'plant, eq. 3.11 only': Joint6SimConfig(params=theta, seed=1),
        'plant, every true-plant effect on': Joint6SimConfig(
            params=theta, seed=1, payload='broom', stribeck_static_level=0.3, cable=CableTubeOptions(),
            measurement=MeasurementOptions(1e-5, 1e-3, 1e-6, 1e-4, 0.1)),
    }
    results = []
    for label, config in configs.items():
        sim = build_joint6_simulator(config)
        torques = [20.0 * math.sin(2 * math.pi * 0.5 * k * config.dt) for k in range(steps)]
        start = time.perf_counter()
        for torque in torques:
            sim.step(torque)
            sim.measure()
        elapsed = time.perf_counter() - start
        results.append((label, steps * config.dt / elapsed))
    return results


def _arm_robot(compiled: bool):  # noqa: ANN202 - irb_sim.robots.ArmRobot
    from irb_sim.robots import ArmRobot

    robot = ArmRobot('irb140', JOINT_NAMES, 1e-3, payload='rated',
                     measurement=MeasurementOptions(1e-5, 1e-3, 1e-6, 1e-4, 0.1), seed=1)
    if not compiled:
        robot.sim._compiled = None
    return robot


def arm_plant_torques(steps: int) -> np.ndarray:
    """The torques of a closed-loop run of the IRB 140 (gravity + a 0.5 Hz sine + damping, 1 kHz): replayed by
    bench_arm_plant so that the controller's own cost stays out of the plant's figure."""
    robot = _arm_robot(True)
    torques = np.empty((steps, 6))
    for k in range(steps):
        torques[k] = (robot.arm.gravity(robot.sim.position) + 2.0 * math.sin(2 * math.pi * 0.5 * k * 1e-3)
                      - 5.0 * robot.sim.velocity)
        robot.step(torques[k])
    return torques


def bench_arm_plant(torques: np.ndarray, compiled: bool = True) -> float:
    """The IRB 140 arm plant as sim_node steps it (ArmRobot.step: the rated payload, Stribeck friction, end
    stops, torque saturation and noise, sensor noise and quantization) under replayed `torques`, x real time;
    with `compiled` False the numpy RK4 path (irb_model.integrator.rk4_step) instead of the compiled step."""
    robot = _arm_robot(compiled)
    robot.step(torques[0])  # compiled on the first call (cached on disk after)
    start = time.perf_counter()
    for tau in torques[1:]:
        robot.step(tau)
    return (len(torques) - 1) * 1e-3 / (time.perf_counter() - start)


def bench_arm_kernel(steps: int) -> float:
    """x real time at 1 kHz of the compiled step alone (irb_model.arm_kernels.sim_step called from Python with
    its arguments ready: what ArmRobot.step costs beyond it is Python)."""
    from irb_model.arm_kernels import sim_step

    robot = _arm_robot(True)
    sim = robot.sim
    arguments = sim.plant.compiled_arguments()
    q, qd, tau, limit = sim.position, sim.velocity, np.ones(6), sim.effort_limit
    imperfections, block = sim._imperfections()[0], np.zeros(8 * steps + 64)
    sim_step(q, qd, tau, limit, 1e-3, imperfections, block, 0, block, 0, *arguments)
    start = time.perf_counter()
    for k in range(steps):
        sim_step(q, qd, tau, limit, 1e-3, imperfections, block, 6 * k, block, 6 * k, *arguments)
    return steps * 1e-3 / (time.perf_counter() - start)


def bench_aba_floor(steps: int) -> float:
    """x real time at 1 kHz of the four Pinocchio aba calls an RK4 step of the IRB 140 makes, alone."""
    import pinocchio as pin

    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    q, v, tau = np.full(6, 0.1), np.full(6, 0.2), np.ones(6)
    start = time.perf_counter()
    for _ in range(4 * steps):
        pin.aba(arm.model, arm.data, q, v, tau)
    return steps * 1e-3 / (time.perf_counter() - start)


def bench_arm_calls(calls: int) -> list[tuple[str, float]]:
    """Microseconds per call: the model's inverse dynamics and regressor, and bare Pinocchio on its model."""
    import pinocchio as pin

    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    rng = np.random.default_rng(1)
    states = [rng.uniform(-1, 1, (3, 6)) for _ in range(100)]
    data = arm.model.createData()
    cases = {
        'ArmModel.inverse_dynamics (rnea + friction)': lambda q, v, a: arm.inverse_dynamics(q, v, a),
        'bare pin.rnea': lambda q, v, a: pin.rnea(arm.model, data, q, v, a),
        'ArmModel.regressor': lambda q, v, a: arm.regressor(q, v, a),
        'bare pin.computeJointTorqueRegressor': lambda q, v, a: pin.computeJointTorqueRegressor(
            arm.model, data, q, v, a),
        'ArmModel.forward_dynamics (aba - friction)': lambda q, v, a: arm.forward_dynamics(q, v, a),
        'bare pin.aba': lambda q, v, a: pin.aba(arm.model, data, q, v, a),
    }
    results = []
    for label, call in cases.items():
        start = time.perf_counter()
        for k in range(calls):
            call(*states[k % 100])
        results.append((label, (time.perf_counter() - start) / calls * 1e6))
    return results


def bench_lockstep(duration: float, domain_id: int, publish_clock: bool, composed: bool,
                   robot: str = '') -> float:
    """sim_node (lockstep) + pd_node, as two processes or composed in one (irb_compose); x real time. With
    `robot`, both run the whole arm (pd_node's six-joint PD + gravity)."""
    log = Path(tempfile.mkdtemp(prefix='irb-bench-'))
    sim_parameters = {'mode': 'lockstep', 'duration': duration, 'publish_clock': publish_clock}
    controller_parameters: dict = {}
    if robot:
        sim_parameters['robot'] = robot
        controller_parameters = {'robot': robot, 'gravity_compensation': True,
                                 'arm.positions': [0.3, 0.2, -0.2, 0.5, 0.4, 1.0]}
    if composed:
        params_file = log / 'params.yaml'
        params_file.write_text(yaml.safe_dump({'sim_node': {'ros__parameters': sim_parameters},
                                               'pd_node': {'ros__parameters': controller_parameters}}))
        sim = NodeProcess('irb_compose', None, domain_id=domain_id, log_path=log / 'compose.log',
                          extra_args=['sim_node', 'pd_node', '--ros-args', '--params-file', str(params_file)])
        controller = None
    else:
        sim = NodeProcess('sim_node', sim_parameters, domain_id=domain_id, log_path=log / 'sim.log')
        controller = NodeProcess('pd_node', controller_parameters, domain_id=domain_id, log_path=log / 'pd.log')
    try:
        if sim.wait(timeout=duration * 5 + 60) != 0:
            raise RuntimeError(f'sim_node failed:\n{sim.output()}')
    finally:
        if controller is not None:
            controller.stop()
        sim.stop()
    match = re.search(r'\(([\d.]+)x real time', sim.output())
    if not match:
        raise RuntimeError(f'no timing line in sim_node output:\n{sim.output()}')
    return float(match.group(1))


def bench_floor_one_process(round_trips: int, domain_id: int) -> float:
    script = str(Path(__file__).with_name('pingpong.py'))
    result = subprocess.run([sys.executable, script, 'both', str(round_trips)], env=_env(domain_id),
                            capture_output=True, text=True, timeout=300)
    match = re.search(r'round trips per second: ([\d.]+)', result.stdout)
    if not match:
        raise RuntimeError(f'ping-pong failed:\n{result.stdout}{result.stderr}')
    return float(match.group(1))


def bench_floor(round_trips: int, domain_id: int) -> float:
    script = str(Path(__file__).with_name('pingpong.py'))
    log = Path(tempfile.mkdtemp(prefix='irb-bench-'))
    with open(log / 'pong.log', 'w') as pong_log:
        pong = subprocess.Popen([sys.executable, script, 'pong'], env=_env(domain_id), stdout=pong_log,
                                stderr=subprocess.STDOUT)
        try:
            result = subprocess.run([sys.executable, script, 'ping', str(round_trips)], env=_env(domain_id),
                                    capture_output=True, text=True, timeout=300)
        finally:
            pong.terminate()
            pong.wait(timeout=10)
    match = re.search(r'round trips per second: ([\d.]+)', result.stdout)
    if not match:
        raise RuntimeError(f'ping-pong failed:\n{result.stdout}{result.stderr}')
    return float(match.group(1))


def bench_identification(duration: float, repeats: int = 3) -> tuple[float, float, float]:
    """(end-to-end s, floor s, ratio), each the best of `repeats`."""
    from irb_bags import read_joint_run
    from irb_ident.cli.excite import main as excite
    from irb_ident.thesis.identify import JointSignals, identify, regression

    bag = Path(tempfile.mkdtemp(prefix='irb-bench-')) / 'fourier-100s'
    with open(os.devnull, 'w') as sink:
        stdout, stderr = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = sink
        try:
            code = excite(['--excitation', 'fourier', '--duration', str(duration), '--seed', '1', '--cable',
                           '--position-noise', '1e-4', '--velocity-noise', '1e-2', '--out', str(bag)])
        finally:
            sys.stdout, sys.stderr = stdout, stderr
    if code != 0:
        raise RuntimeError('irb-excite failed in the benchmark')
    end_to_end, floor = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        run = read_joint_run(bag)
        identify(JointSignals.from_record(run.t, run.q, run.qd, run.u))
        end_to_end.append(time.perf_counter() - start)
        signals = JointSignals.from_record(run.t, run.q, run.qd, run.u)
        y, phi = regression(signals)
        start = time.perf_counter()
        run = read_joint_run(bag)
        np.linalg.lstsq(phi, y, rcond=None)
        floor.append(time.perf_counter() - start)
    return min(end_to_end), min(floor), min(end_to_end) / min(floor)


def bench_arm_identification(duration: float, repeats: int = 2) -> tuple[float, float, float]:
    """Whole-arm identification of a `duration` s, 1 kHz, six-joint bag: (end to end [s], floor [s],
    ratio). Floor: read the bag, build the base regressor with Pinocchio on every sample, one least-squares
    solve. End to end: irb_ident.arm.identify.identify_arm (filters, lag search, parallel decimation, WLS) on the
    same bag, reading included. The bag holds torques of the IRB 140's inverse dynamics along smooth motion."""
    from irb_bags import read_arm_run, write_arm_bag
    from irb_ident.arm.identify import identify_arm
    from irb_ident.arm.processing import ArmSignals
    from irb_model.regressor import BaseParameters, StandardModel
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    t = np.arange(int(duration * 1000)) / 1000.0
    rng = np.random.default_rng(5)
    frequencies, phases = rng.uniform(0.1, 0.8, (6, 3)), rng.uniform(0, 6.3, (6, 3))
    angle = 2 * np.pi * frequencies[None] * t[:, None, None] + phases[None]
    q = 0.3 * np.sin(angle).sum(axis=2)
    qd = 0.3 * (2 * np.pi * frequencies * np.cos(angle)).sum(axis=2)
    qdd = -0.3 * ((2 * np.pi * frequencies) ** 2 * np.sin(angle)).sum(axis=2)
    tau = np.array([arm.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
    bag = write_arm_bag(Path(tempfile.mkdtemp(prefix='irb-bench-')) / 'arm', t, q, qd, tau, arm.joint_names)
    base = BaseParameters.of(StandardModel(arm))
    floor, end_to_end = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        run = read_arm_run(bag)
        w = base.columns(base.standard.regressor(run.q, run.qd, np.gradient(run.qd, 1e-3, axis=0)))
        np.linalg.lstsq(w, run.effort.ravel(), rcond=None)
        floor.append(time.perf_counter() - start)
        start = time.perf_counter()
        run = read_arm_run(bag)
        identify_arm(arm, ArmSignals.from_record(run.t, run.q, run.effort, arm.joint_names), estimator='wls')
        end_to_end.append(time.perf_counter() - start)
    return min(end_to_end), min(floor), min(end_to_end) / min(floor)


def bench_latency(duration: float, domain_id: int, robot: str = '') -> dict[str, float]:
    """pbrc_node (joint 6, or with `robot` the whole arm: robot:=NAME, the defaults of
    irb_control/config/pbrc_node_irb140.yaml) and tools/latency.py playing the robot, two processes: p50 / p99 /
    max [ms], lost cycles, cycles, lost [%], all-zero (fault) answers."""
    log = Path(tempfile.mkdtemp(prefix='irb-bench-'))
    probe = [sys.executable, str(Path(__file__).with_name('latency.py')), '--duration', str(duration)]
    probe += ['--robot', robot] if robot else []
    controller = NodeProcess('pbrc_node', {'robot': robot} if robot else {}, domain_id=domain_id,
                             log_path=log / 'pbrc.log')
    try:
        result = subprocess.run(probe, env=_env(domain_id), capture_output=True, text=True, timeout=duration + 150)
    finally:
        controller.stop()
    match = re.search(r'latency p50 ([\d.]+) ms  p99 ([\d.]+) ms  max ([\d.]+) ms  lost cycles (\d+) of (\d+) '
                      r'\(([\d.]+) %\)', result.stdout)
    if result.returncode != 0 or not match:
        raise RuntimeError(f'latency probe failed:\n{result.stdout}{result.stderr}\npbrc_node:\n{controller.output()}')
    p50, p99, peak, lost, cycles, share = (float(g) for g in match.groups())
    return {'p50': p50, 'p99': p99, 'max': peak, 'lost': lost, 'cycles': cycles, 'lost_percent': share,
            'zero_answers': float(re.search(r'all zero (\d+)', result.stdout).group(1))}


PBRC_STATE_TARGET = 100.0  # us, a controller node's handling of one six-joint state


STATE_NODES = {'pbrc_node': 'irb_control.pbrc_node:PbrcNode', 'pd_node': 'irb_control.pd_node:PdNode'}


def bench_state(domain_id: int, node: str = 'pbrc_node', robot: str = '', states: int = 5000) -> float:
    """Microseconds `node`'s state callback (pbrc_node or pd_node, on the control loop) takes for one state (joint
    6, or the `robot`'s six joints), in a child process with the node built as `ros2 run` builds it and fed
    JointState messages directly (its law, reference sampling, checks and the command's publish; not the
    executor's take and deserialization)."""
    module, cls = STATE_NODES[node].split(':')
    script = f"""
import time
import rclpy
from builtin_interfaces.msg import Duration
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
rclpy.init(args=[{node!r}, '--ros-args'] + ({['-p', f'robot:={robot}'] if robot else []!r}))
from {module} import {cls}
node = {cls}()
n = len(node.joints) if hasattr(node, 'joints') else {6 if robot else 1}
names = list(node.joints) if hasattr(node, 'joints') else ['joint_%d' % (i + 1) for i in range(6)][-n:]
state = JointState(name=names, position=[0.1] * n, velocity=[0.0] * n, effort=[0.0] * n)
if hasattr(node, '_on_reference'):
    points = [JointTrajectoryPoint(positions=[0.1] * n, velocities=[0.0] * n, accelerations=[0.0] * n,
                                   time_from_start=Duration(sec=100 * k)) for k in range(3)]
    node._on_reference(JointTrajectory(joint_names=names, points=points))
def run(first, count):
    for k in range(first, first + count):
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * 1000000, 1000000000)
        node._on_state(state)
run(1, 200)
assert not getattr(node, 'fault', ''), node.fault
start = time.perf_counter()
run(200, {states})
print('us a state', 1e6 * (time.perf_counter() - start) / {states})
"""
    result = subprocess.run([sys.executable, '-c', script], env=_env(domain_id), capture_output=True, text=True,
                            timeout=300)
    match = re.search(r'us a state ([\d.]+)', result.stdout)
    if not match:
        raise RuntimeError(f'{node} state benchmark failed:\n{result.stdout}{result.stderr}')
    return float(match.group(1))


def latency_line(label: str, figures: dict[str, float]) -> str:
    ok = ('ok' if figures['p99'] <= LATENCY_P99_TARGET else 'MISSED',
          'ok' if figures['lost_percent'] <= LATENCY_LOST_TARGET else 'MISSED')
    lost = f'{figures["lost"]:.0f}/{figures["cycles"]:.0f} ({figures["lost_percent"]:.2f} %)'
    zero = f'; {figures["zero_answers"]:.0f} all-zero (fault) answers' if figures['zero_answers'] else ''
    return (f'{label:<28}{figures["p50"]:>8.3f}{figures["p99"]:>8.3f}{figures["max"]:>9.2f}  {lost:<20}'
            f'p99 {ok[0]}, lost {ok[1]}{zero}')


EGM_P99_TARGET = 0.5  # ms, EgmRobot received -> EgmSensor sent


def bench_egm(duration: float, domain_id: int, priority: int = 0, garbage_rate: float = 0.0) -> str:
    """egm_driver_node answering irb-fake-egm at 250 Hz over UDP for `duration` s (with `garbage_rate` unusable
    datagrams a second beside the messages: a flood): the driver's answer time (kernel receive time -> sent)
    p50 / p99 / max and the fake's round trips later than one cycle."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    log = Path(tempfile.mkdtemp(prefix='irb-bench-'))
    driver = NodeProcess('egm_driver_node', {'port': port, 'realtime_priority': priority}, domain_id=domain_id,
                         log_path=log / 'egm.log')
    try:
        if not driver.wait_for_output('EGM driver for', timeout=60):
            raise RuntimeError(f'egm_driver_node did not start:\n{driver.output()}')
        fake = subprocess.run([find_executable('irb-fake-egm'), '--port', str(port), '--duration', str(duration),
                               '--garbage-rate', str(garbage_rate)], capture_output=True, text=True,
                              timeout=duration + 60)
    finally:
        driver.stop()
    answer = re.search(r'answer time .*? p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms over (\d+) answers; '
                       r'(\d+) above 1 ms', driver.output())
    trip = re.search(r'round trip p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; (\d+) of (\d+)', fake.stdout)
    if fake.returncode != 0 or not answer or not trip:
        raise RuntimeError(f'EGM benchmark failed:\n{fake.stdout}{fake.stderr}\n{driver.output()}')
    p50, p99, peak, count, above = answer.groups()
    ok = 'ok' if float(p99) <= EGM_P99_TARGET else 'MISSED'
    return (f'driver answer time p50 {p50} ms, p99 {p99} ms (target <= {EGM_P99_TARGET:g} ms: {ok}), max {peak} ms '
            f'over {count} answers, {above} above 1 ms;\nround trip at the controller p50 {trip.group(1)} ms, p99 '
            f'{trip.group(2)} ms; {trip.group(4)} of {trip.group(5)} answers later than the 4 ms cycle')


_EGM_ECHO = """
import socket, sys
from irb_driver.egm import EgmError, encode_sensor, parse_robot
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(('127.0.0.1', 0))
print(sock.getsockname()[1], flush=True)
while True:
    data, source = sock.recvfrom(65536)
    try:
        frame = parse_robot(data)
    except EgmError:
        continue
    sock.sendto(encode_sensor(frame.seqno, frame.controller_time, frame.positions, [0.0] * len(frame.positions)),
                source)
"""


def bench_egm_floor(duration: float) -> str:
    """The floor of the EGM answer: a bare Python UDP loop (parse the EgmRobot, encode and send an EgmSensor
    holding the feedback; no ROS, no guard, no thread beside it) answering irb-fake-egm at 250 Hz; the round trip
    the fake measures, as for the driver."""
    echo = subprocess.Popen([sys.executable, '-c', _EGM_ECHO], stdout=subprocess.PIPE, text=True)
    try:
        port = int(echo.stdout.readline())
        fake = subprocess.run([find_executable('irb-fake-egm'), '--port', str(port), '--duration', str(duration)],
                              capture_output=True, text=True, timeout=duration + 60)
    finally:
        echo.kill()
        echo.wait(timeout=10)
    trip = re.search(r'round trip p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; (\d+) of (\d+)', fake.stdout)
    if fake.returncode != 0 or not trip:
        raise RuntimeError(f'EGM floor benchmark failed:\n{fake.stdout}{fake.stderr}')
    return (f'floor: a bare Python UDP loop answering the same fake: round trip p50 {trip.group(1)} ms, p99 '
            f'{trip.group(2)} ms; {trip.group(4)} of {trip.group(5)} answers later than the 4 ms cycle')


def print_egm(duration: float, domain_id: int) -> None:
    """The EGM driver's answer times, alone and beside a flood of 1250 unusable datagrams a second, and the floor."""
    for title, rate in (('', 0.0), (', 1250 unusable datagrams/s beside the messages', 1250.0)):
        print(f'\nEGM driver at 250 Hz over UDP ({duration:g} s{title}):\n  '
              + bench_egm(duration, domain_id, garbage_rate=rate).replace('\n', '\n  '))
    print('  ' + bench_egm_floor(duration))


def bench_bags(repeats: int = 3) -> list[tuple[str, float, float]]:
    """(label, seconds, floor seconds) for reading a 45000-message six-joint bag and importing the TX40 CSVs."""
    from mcap.reader import make_reader

    from irb_bags import read_arm_run, write_arm_bag
    from irb_bags.cli import main as bag_main

    rng = np.random.default_rng(4)
    n = 45_000
    names = [f'joint_{k}' for k in range(1, 7)]
    folder = Path(tempfile.mkdtemp(prefix='irb-bench-'))
    bag = write_arm_bag(folder / 'big', np.arange(n) * 2e-4, rng.normal(size=(n, 6)), rng.normal(size=(n, 6)),
                        rng.normal(size=(n, 6)), names)
    (mcap_file,) = bag.glob('*.mcap')

    def raw() -> None:
        with open(mcap_file, 'rb') as stream:
            for _ in make_reader(stream).iter_messages():
                pass

    def best(function) -> float:  # noqa: ANN001
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
        return min(times)

    rows = [("read_arm_run, 45000 msgs x 6 / mcap's reader, records only", best(lambda: read_arm_run(bag)), best(raw))]
    tx40 = Path(__file__).resolve().parents[1] / 'data' / 'tx40'
    if (tx40 / 'pos_read_data.csv').is_file():
        out = folder / 'tx40'

        def import_tx40() -> None:
            shutil.rmtree(out, ignore_errors=True)
            with contextlib.redirect_stdout(io.StringIO()):
                code = bag_main(['import', '--positions', str(tx40 / 'pos_read_data.csv'), '--torques',
                                str(tx40 / 'curr_data.csv'), '--motor-side', '--robot', str(tx40 / 'tx40.urdf'),
                                '--rate', '5000', '--offsets=0,-pi/2,pi/2,0,0,0', '--out', str(out)])
            if code != 0:
                raise RuntimeError(f'irb-bag import exited {code}')

        def csv_floor() -> None:
            for name in ('pos_read_data.csv', 'curr_data.csv'):
                np.loadtxt(tx40 / name, delimiter=',', skiprows=1)

        rows.append(('irb-bag import, TX40 run (45000 x 6) / np.loadtxt', best(import_tx40), best(csv_floor)))
    return rows


def bench_gap_tracking(stamps: int = 100_000) -> float:
    """recorder_node's per-message gap check (irb_bags.stamps.GapTracker.add) in us a stamp, 1 % of them lost."""
    from irb_bags import GapTracker

    rng = np.random.default_rng(11)
    kept = np.delete(np.arange(stamps) * 1_000_000, rng.choice(stamps, stamps // 100, replace=False)).tolist()
    tracker = GapTracker()
    start = time.perf_counter()
    for stamp in kept:
        tracker.add(stamp)
    return (time.perf_counter() - start) / len(kept) * 1e6


def _env(domain_id: int) -> dict[str, str]:
    return {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--plant-steps', type=int, default=200_000, help='RK4 steps per plant benchmark')
    parser.add_argument('--lockstep-duration', type=float, default=10.0, help='simulated seconds per DDS run [s]')
    parser.add_argument('--domain-id', type=int, default=97, help='ROS_DOMAIN_ID for the DDS benchmarks')
    parser.add_argument('--latency-duration', type=float, default=60.0, help='latency run [s] (default 60)')
    parser.add_argument('--identification-duration', type=float, default=100.0,
                        help='length of the identified bag [s] (default 100)')
    parser.add_argument('--arm-only', action='store_true', help='only the whole-arm benchmarks (5.) and the bags (7.)')
    parser.add_argument('--egm-only', action='store_true', help='only the EGM driver benchmark (6.)')
    args = parser.parse_args(argv)
    if args.egm_only:
        print_egm(args.latency_duration, args.domain_id)
        return 0

    print('Benchmark (2-core machine; ratios measured side by side in this run)\n')
    print(f'{"whole arm (IRB 140)":<52}{"x real time @1 kHz":>20}{"target":>10}')
    torques = arm_plant_torques(min(args.plant_steps, 20_000))
    runs = [(bench_arm_plant(torques), bench_arm_plant(torques, compiled=False), bench_arm_kernel(len(torques)),
             bench_aba_floor(len(torques))) for _ in range(3)]  # interleaved; the best of each (the least disturbed)
    factor, numpy_factor, kernel, aba_floor = (max(column) for column in zip(*runs, strict=True))
    ok = 'ok' if factor >= ARM_PLANT_TARGET else 'MISSED'
    print(f'{"arm plant alone, RK4, every effect on (compiled)":<52}{factor:>20.1f}{ARM_PLANT_TARGET:>9.0f}x  {ok}')
    print(f'{"  the same on the numpy path (the test oracle)":<52}{numpy_factor:>20.1f}{"":>10}  '
          f'(compiled {factor / numpy_factor:.1f}x)')
    print(f'{"  the compiled step-and-measure call alone":<52}{kernel:>20.1f}')
    print(f'{"  floor: four pin.aba calls a step, nothing else":<52}{aba_floor:>20.1f}')
    print('  running lockstep sim_node + pd_node (arm), composed ...', file=sys.stderr, flush=True)
    factor = bench_lockstep(args.lockstep_duration, args.domain_id, True, True, robot='irb140')
    ok = 'ok' if factor >= ARM_LOCKSTEP_TARGET else 'MISSED'
    print(f'{"lockstep sim_node + six-joint PD + g, 1 process":<52}{factor:>20.2f}{ARM_LOCKSTEP_TARGET:>9.0f}x  {ok}')
    print('  running the DDS ping-pong floor, 1 process ...', file=sys.stderr, flush=True)
    floor_one = bench_floor_one_process(round(args.lockstep_duration * 1000), args.domain_id) / 1000.0
    print(f'{"  floor: bare DDS ping-pong of the messages, 1 process":<52}{floor_one:>20.2f}'
          f'{"":>10}  (lockstep {factor / floor_one:.2f} of it)')
    print(f'\n{"model calls (IRB 140, random states)":<52}{"us per call":>20}')
    for label, micros in bench_arm_calls(20_000):
        print(f'{label:<52}{micros:>20.2f}')
    print('  running the whole-arm identification of a 60 s bag ...', file=sys.stderr, flush=True)
    total, floor_s, ratio = bench_arm_identification(60.0)
    ok = 'ok' if ratio <= ARM_IDENTIFICATION_TARGET else 'MISSED'
    print(f'\n{"arm identification, 60 s at 1 kHz, 6 joints":<52}{"end to end / floor":>20}{"target":>10}')
    print(f'{f"  {total:.2f} s / {floor_s:.2f} s (read + regressor + lstsq)":<52}{ratio:>20.2f}'
          f'{ARM_IDENTIFICATION_TARGET:>9.0f}x  {ok}')
    print(f'\n{"bags":<52}{"s / floor s":>20}{"ratio":>10}')
    for label, seconds, floor_s in bench_bags():
        print(f'{label:<52}{f"{seconds:.3f} / {floor_s:.3f}":>20}{seconds / floor_s:>10.2f}')
    gap_us = bench_gap_tracking()
    print(f'{"recorder_node gap check, us a message / 1 kHz budget":<52}{f"{gap_us:.2f} / 1000":>20}'
          f'{gap_us / 1000:>10.4f}')
    if args.arm_only:
        return 0
    print()
    print(f'{"case":<52}{"x real time @1 kHz":>20}{"target":>10}')
    for label, factor in bench_plant(args.plant_steps):
        print(f'{label:<52}{factor:>20.1f}{PLANT_TARGET:>9.0f}x  {"ok" if factor >= PLANT_TARGET else "MISSED"}')
    cases = {(composed, clock): f'lockstep sim_node + pd_node, {"1 process" if composed else "2 processes"}, '
             f'/clock {"on" if clock else "off"}' for composed in (False, True) for clock in (True, False)}
    lockstep = {}
    for (composed, clock), label in cases.items():
        print(f'  running {label} ...', file=sys.stderr, flush=True)
        lockstep[composed, clock] = bench_lockstep(args.lockstep_duration, args.domain_id, clock, composed)
    print('  running the DDS ping-pong floor ...', file=sys.stderr, flush=True)
    floor = bench_floor(round(args.lockstep_duration * 1000), args.domain_id) / 1000.0
    floor_one = bench_floor_one_process(round(args.lockstep_duration * 1000), args.domain_id) / 1000.0
    for key, label in cases.items():
        ok = 'ok' if lockstep[key] >= LOCKSTEP_TARGET else 'MISSED'
        print(f'{label:<52}{lockstep[key]:>20.2f}{LOCKSTEP_TARGET:>9.0f}x  {ok}')
    print(f'{"reference: bare DDS ping-pong, 2 processes":<52}{floor:>20.2f}')
    print(f'{"reference: bare DDS ping-pong, 1 process":<52}{floor_one:>20.2f}')
    print('  running identification of a 100 s bag ...', file=sys.stderr, flush=True)
    total, floor_time, ratio = bench_identification(args.identification_duration)
    ok = 'ok' if ratio <= IDENTIFICATION_TARGET else 'MISSED'
    print(f'\n{"case":<52}{"seconds":>20}{"target":>10}')
    print(f'{"identification, 100 s at 1 kHz, end to end":<52}{total:>20.3f}')
    print(f'{"floor: read the bag + one lstsq on its regressor":<52}{floor_time:>20.3f}')
    print(f'{"ratio end to end / floor":<52}{ratio:>20.2f}{IDENTIFICATION_TARGET:>9.0f}x  {ok}')
    print(f'\n{"one state handled (in process, no executor)":<52}{"us":>20}{"target":>10}')
    for node in STATE_NODES:
        for label, robot in (('joint 6', ''), ('IRB 140, six joints', 'irb140')):
            micros = bench_state(args.domain_id, node, robot)
            ok = 'ok' if micros <= PBRC_STATE_TARGET else 'MISSED'
            print(f'{f"  {node}, {label}":<52}{micros:>20.1f}{PBRC_STATE_TARGET:>9.0f}   {ok}')
    latency = {}
    for label, robot in (('joint 6', ''), ('IRB 140, six joints', 'irb140')):
        print(f'  running pbrc_node latency ({label}) at 1 kHz for {args.latency_duration:g} s ...', file=sys.stderr,
              flush=True)
        latency[label] = bench_latency(args.latency_duration, args.domain_id, robot)
    print(f'\npbrc_node closed-loop latency at 1 kHz, real time, 2 processes, {args.latency_duration:g} s each '
          f'(targets p99 <= {LATENCY_P99_TARGET:g} ms, lost <= {LATENCY_LOST_TARGET:g} %):')
    print(f'{"  controller":<28}{"p50 ms":>8}{"p99 ms":>8}{"max ms":>9}  {"lost cycles":<20}target')
    for label, figures in latency.items():
        print(latency_line(f'  {label}', figures))
    print(f'  floor: the bare DDS ping-pong round trip between 2 processes, {1.0 / floor:.3f} ms (this run)')
    print(f'  running egm_driver_node against irb-fake-egm for {args.latency_duration:g} s ...', file=sys.stderr,
          flush=True)
    print_egm(args.latency_duration, args.domain_id)
    print(f'\nlockstep / ping-pong with /clock on: {lockstep[False, True] / floor:.2f} (2 processes), '
          f'{lockstep[True, True] / floor_one:.2f} (1 process). Each lockstep step is one state/command round '
          'trip over the middleware, so the ping-pong rate bounds it.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
