"""irb-fake-egm: a stand-in for an ABB controller in an EGM joint session, on localhost, for tests and demos.

Every `cycle` s it sends an EgmRobot (joint feedback of the simulated arm, motors / RAPID / MCI states) to the
driver's UDP port and reads the EgmSensor answers. The arm follows them under an internal servo, as ABB's
position-and-speed guidance does (joint EGM, `EGMRunJoint ... \\PosCorrGain`):

    v_cmd = speed_ref + pos_corr_gain (pos_ref - q),   |v - v_prev| <= max_speed_deviation dt,  q' = v

(a first-order lag of time constant 1/pos_corr_gain towards the position reference, the speed reference fed
forward, the speed change capped as `MaxSpeedDeviation` caps it [rad/s^2 here]). Without answers it keeps moving
at the last speed until `comm_timeout` (RAPID's \\CommTimeout), then stops the session (MCI stopped, speed
ramped to zero). It also writes the motor-torque test-signal log a RAPID background task would (TestSignRead of
signal 4002 per axis at the EGM rate) as CSV (time [s], joint, torque [N m]): the torque is the arm model's
inverse dynamics along the motion (irb_model.arm, with its friction), plus white noise, one row per cycle at the
cycle's middle (the acceleration is constant over a cycle: t - cycle/2, with the state there).

Faults for tests (each a probability per message, or a time): drop, delay (held back one cycle), reorder (swap
with the next), seqno reset at a time, unknown protobuf fields appended, motors off from a time, the controller's
clock stepped by some seconds from a time, a flood of unusable datagrams from the same port.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import os
import signal
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from irb_driver.egm import EgmError, encode_robot, encode_sensor, parse_sensor

DEFAULT_PORT = 6511
# An unknown field (number 99, wire type 2: length-delimited, 3 bytes): a newer RobotWare's extension that a v1.1
# parser skips. Its key (99 << 3) | 2 = 794 is the varint 0x9a 0x06.
UNKNOWN_FIELD = bytes([0x9A, 0x06, 0x03]) + b'ABC'


@dataclass
class Faults:
    drop: float = 0.0
    delay: float = 0.0
    reorder: float = 0.0
    seqno_reset_at: float = math.inf  # s
    unknown_fields: bool = False
    motors_off_at: float = math.inf  # s
    clock_step_at: float = math.inf  # s: from then on the controller's clock reads `clock_step` s off
    clock_step: float = 0.0  # s
    garbage_rate: float = 0.0  # unusable datagrams a second sent beside the messages (a flood), from the same port


@dataclass
class ServoOptions:
    pos_corr_gain: float = 20.0  # 1/s
    max_speed_deviation: float = 20.0  # rad/s^2
    comm_timeout: float = 1.0  # s
    torque_noise: float = 0.0  # N m


@dataclass
class FakeController:
    """The controller side, stepped by `tick` (time in s since the start) and fed answers by `receive`."""

    arm: object  # irb_model.arm.ArmModel
    start: np.ndarray
    cycle: float = 0.004
    servo: ServoOptions = field(default_factory=ServoOptions)
    faults: Faults = field(default_factory=Faults)
    seed: int = 0

    def __post_init__(self) -> None:
        self.q = np.array(self.start, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.reference: tuple[np.ndarray, np.ndarray] | None = None
        self.last_answer = -math.inf
        self.seqno = 0
        self.running = True  # the EGM session (MCI) runs until the communication times out
        self.rng = np.random.default_rng(self.seed)
        self.torque_log: list[tuple[float, np.ndarray]] = []
        self.answers = 0
        self.rejected = 0
        self._held: list[tuple[int, bytes]] = []
        self.dropped = self.delayed = self.reordered = 0  # faults injected
        self._swap = False
        self.sent_at: dict[int, float] = {}  # seqno -> when its EgmRobot went out (serve's clock) [s]
        self.round_trips: list[float] = []  # s, EgmRobot sent -> its EgmSensor back
        self._reset_done = False
        self.top_speed = np.zeros_like(self.q)  # rad/s, the arm's largest speed per joint over the run
        self.garbage_sent = 0

    def receive(self, data: bytes, t: float) -> None:
        try:
            frame = parse_sensor(data)
        except EgmError:
            self.rejected += 1
            return
        if len(frame.positions) != len(self.q):
            self.rejected += 1
            return
        sent = self.sent_at.pop(frame.seqno, None)
        if sent is not None:
            self.round_trips.append(t - sent)
        speeds = np.array(frame.speeds) if frame.speeds else np.zeros_like(self.q)
        self.reference = (np.array(frame.positions), speeds)
        self.last_answer = t
        self.answers += 1

    def tick(self, t: float) -> list[tuple[int, bytes]]:
        """Advance the arm one cycle to time t and return the (seqno, datagram)s to send now (0, 1 or 2: faults)."""
        dt = self.cycle
        velocity = self.qd
        if self.running and self.reference is not None and t - self.last_answer <= self.servo.comm_timeout:
            pos_ref, speed_ref = self.reference
            wanted = speed_ref + self.servo.pos_corr_gain * (pos_ref - self.q)
        elif self.running and self.reference is not None:  # no answers for comm_timeout: ERR_UDPUC_COMM, stop
            self.running, wanted = False, np.zeros_like(self.q)
        else:
            wanted = velocity if self.reference is not None and self.running else np.zeros_like(self.q)
        step = self.servo.max_speed_deviation * dt
        new_velocity = velocity + np.clip(wanted - velocity, -step, step)
        acceleration = (new_velocity - velocity) / dt
        # the torque of this cycle's constant acceleration, logged at the cycle's middle with the state there: at
        # t itself the acceleration jumps, and a sample taken there with either side's would sit half a cycle off
        # (2 ms, what the alignment found once the servo jerked)
        middle = self.q + 0.5 * velocity * dt + 0.125 * acceleration * dt**2, 0.5 * (velocity + new_velocity)
        torque = self.arm.inverse_dynamics(*middle, acceleration)
        self.q = self.q + 0.5 * (velocity + new_velocity) * dt
        self.qd = new_velocity
        self.top_speed = np.maximum(self.top_speed, np.abs(new_velocity))
        if self.servo.torque_noise > 0:
            torque = torque + self.servo.torque_noise * self.rng.standard_normal(len(torque))
        self.torque_log.append((t - 0.5 * dt, torque))
        if t >= self.faults.seqno_reset_at and not self._reset_done:
            self.seqno, self._reset_done = 0, True
        else:
            self.seqno += 1
        motors = 'off' if t >= self.faults.motors_off_at else 'on'
        clock = t + (self.faults.clock_step if t >= self.faults.clock_step_at else 0.0)
        data = encode_robot(self.seqno, clock, self.q, motors=motors, mci='running' if self.running else 'stopped',
                            feedback_time=clock)
        if self.faults.unknown_fields:
            data += UNKNOWN_FIELD
        message = (self.seqno, data)
        held, swap = self._held, self._swap
        self._held, self._swap = [], False
        if self.rng.random() < self.faults.drop:
            self.dropped += 1
            return held
        if self.rng.random() < self.faults.delay:  # one cycle late, still in order
            self._held, self.delayed = [message], self.delayed + 1
            return held
        if self.rng.random() < self.faults.reorder:  # sent after the next one
            self._held, self._swap, self.reordered = [message], True, self.reordered + 1
            return held
        return [message, *held] if swap else [*held, message]

    def garbage(self, t: float) -> list[bytes]:
        """The unusable datagrams due by time t (garbage_rate a second): in turn random bytes, this cycle's
        EgmRobot cut to 66 bytes (its motor and EGM states lost) and an EgmSensor (the wrong message)."""
        due = int(self.faults.garbage_rate * (t + self.cycle)) - self.garbage_sent
        out = []
        for _ in range(max(0, due)):
            kind = self.garbage_sent % 3
            if kind == 0:
                out.append(self.rng.bytes(int(self.rng.integers(1, 200))))
            elif kind == 1:
                out.append(encode_robot(self.seqno + 1, t, self.q)[:66])
            else:
                out.append(encode_sensor(self.seqno, t, self.q, np.zeros_like(self.q)))
            self.garbage_sent += 1
        return out

    def write_torque_log(self, path: Path, joint_names: Sequence[str]) -> None:
        """CSV: time [s], joint, torque [N m], one row per joint and cycle (the RAPID task's TestSignRead log)."""
        with open(path, 'w', newline='') as handle:
            writer = csv.writer(handle)
            writer.writerow(['time', 'joint', 'torque'])
            for t, torque in self.torque_log:
                for name, value in zip(joint_names, torque, strict=True):
                    writer.writerow([f'{t:.6f}', name, f'{value:.6f}'])


def serve(controller: FakeController, host: str, port: int, duration: float) -> None:
    """Run the controller against a driver at host:port for `duration` s of real time."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    start = time.monotonic()
    k = 0
    try:
        while True:
            t = k * controller.cycle
            if t > duration:
                break
            for seqno, data in controller.tick(t):
                sock.sendto(data, (host, port))
                controller.sent_at[seqno] = time.monotonic() - start
            for data in controller.garbage(t):
                sock.sendto(data, (host, port))
            deadline = start + (k + 1) * controller.cycle
            while (remaining := deadline - time.monotonic()) > 0:
                sock.settimeout(remaining)  # blocks until an answer or the next cycle is due (no polling)
                try:
                    data, _ = sock.recvfrom(65536)
                except TimeoutError:
                    break
                controller.receive(data, time.monotonic() - start)
            k += 1
    finally:
        sock.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='irb-fake-egm', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--port', type=int, default=DEFAULT_PORT, help='the driver\'s UDP port (default 6511)')
    parser.add_argument('--host', default='127.0.0.1', help='the driver\'s address (default 127.0.0.1)')
    parser.add_argument('--robot', default='irb140', help='robot description (irb-robot list; default irb140)')
    parser.add_argument('--start', type=float, nargs='+', help='initial joint positions [rad] (default all zero)')
    parser.add_argument('--duration', type=float, default=10.0, help='how long to run [s] (default 10)')
    parser.add_argument('--cycle', type=float, default=0.004, help='EGM cycle [s] (default 0.004: 250 Hz)')
    parser.add_argument('--torque-log', type=Path, help='write the motor-torque test-signal log (CSV) here')
    parser.add_argument('--torque-noise', type=float, default=0.0, help='white noise on the logged torque [N m]')
    parser.add_argument('--pos-corr-gain', type=float, default=20.0, help='servo position gain [1/s] (default 20)')
    parser.add_argument('--max-speed-deviation', type=float, default=20.0,
                        help='cap on the speed change [rad/s^2] (default 20)')
    parser.add_argument('--comm-timeout', type=float, default=1.0, help='stop after this long without answers [s]')
    faults = parser.add_argument_group('faults')
    faults.add_argument('--drop', type=float, default=0.0, help='probability of dropping a message')
    faults.add_argument('--delay', type=float, default=0.0, help='probability of sending a message one cycle late')
    faults.add_argument('--reorder', type=float, default=0.0, help='probability of swapping it with the next')
    faults.add_argument('--seqno-reset-at', type=float, default=math.inf, help='reset seqno to 0 at this time [s]')
    faults.add_argument('--unknown-fields', action='store_true', help='append a field a v1.1 parser does not know')
    faults.add_argument('--motors-off-at', type=float, default=math.inf, help='report motors off from this time [s]')
    faults.add_argument('--clock-step-at', type=float, default=math.inf,
                        help='step the controller\'s clock (header and feedback time) at this time [s]')
    faults.add_argument('--clock-step', type=float, default=0.0, help='by this much [s] (negative: back)')
    faults.add_argument('--garbage-rate', type=float, default=0.0,
                        help='unusable datagrams a second sent beside the messages from the same port (a flood)')
    parser.add_argument('--seed', type=int, default=0, help='random seed of the faults and the torque noise')
    parser.add_argument('--realtime-priority', type=int, default=0,
                        help='SCHED_FIFO priority 1..99 of the cycle loop, as a real controller keeps its cycle '
                             '(default 0: the default scheduler; not granted: a warning)')
    args = parser.parse_args(argv)
    for name in ('drop', 'delay', 'reorder'):
        if not 0.0 <= getattr(args, name) <= 1.0:
            parser.error(f'--{name} is a probability in [0, 1]')
    if not (0 < args.port < 65536 and args.cycle > 0 and args.duration > 0):
        parser.error('--port must be 1..65535, --cycle and --duration > 0')
    if not 0 <= args.realtime_priority <= 99:
        parser.error('--realtime-priority must be 0..99')
    from irb_model.robots import load_robot
    try:
        arm = load_robot(args.robot)
    except ValueError as error:
        parser.error(str(error))
    start = np.zeros(arm.n) if args.start is None else np.array(args.start, dtype=float)
    if start.shape != (arm.n,):
        parser.error(f'--start needs {arm.n} values')
    controller = FakeController(arm, start, args.cycle, ServoOptions(args.pos_corr_gain, args.max_speed_deviation,
                                                                     args.comm_timeout, args.torque_noise),
                                Faults(args.drop, args.delay, args.reorder, args.seqno_reset_at, args.unknown_fields,
                                       args.motors_off_at, args.clock_step_at, args.clock_step, args.garbage_rate),
                                args.seed)
    print(f'irb-fake-egm: {arm.name} sending EgmRobot every {args.cycle * 1e3:g} ms to {args.host}:{args.port} '
          f'for {args.duration:g} s', flush=True)
    # SIGINT ends the run (and the summary and torque log are still written) even when the fake was started with
    # SIGINT ignored, as a shell starts a background job: Python keeps an inherited SIG_IGN.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if args.realtime_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.realtime_priority))
        except OSError as error:
            print(f'irb-fake-egm: --realtime-priority {args.realtime_priority} not granted '
                  f'({error.strerror or error}); the default scheduler', flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        serve(controller, args.host, args.port, args.duration)
    print(f'irb-fake-egm: {len(controller.torque_log)} cycles, {controller.answers} answers, '
          f'{controller.rejected} rejected; session {"running" if controller.running else "stopped"}; faults: '
          f'{controller.dropped} dropped, {controller.delayed} delayed, {controller.reordered} reordered, '
          f'{controller.garbage_sent} unusable sent', flush=True)
    print(f'irb-fake-egm: arm moved max {np.abs(controller.q - start).max():.9f} rad from its start; top speed '
          f'{" ".join(f"{v:.4f}" for v in controller.top_speed)} rad/s', flush=True)
    if controller.reference is not None:
        positions, speeds = controller.reference
        print(f'irb-fake-egm: last reference speed max {np.abs(speeds).max():.6f} rad/s, |reference - position| max '
              f'{np.abs(positions - controller.q).max():.6f} rad; arm speed at the end max '
              f'{np.abs(controller.qd).max():.6f} rad/s', flush=True)
    if controller.round_trips:
        trips = np.array(controller.round_trips) * 1e3
        late = int(np.count_nonzero(trips > args.cycle * 1e3))
        print(f'irb-fake-egm: round trip p50 {np.percentile(trips, 50):.3f} ms, p99 {np.percentile(trips, 99):.3f} ms, '
              f'max {trips.max():.3f} ms; {late} of {len(trips)} answers later than one cycle', flush=True)
    if args.torque_log:
        controller.write_torque_log(args.torque_log, arm.joint_names)
        print(f'irb-fake-egm: wrote {args.torque_log}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
