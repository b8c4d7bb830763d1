"""make demo: the simulated IRB 140 joint 6 over ROS 2, driven by a short excitation, and what it saw.

1. Lockstep: sim_node (true plant: cable tube, sensor noise and quantization, seed 1) and pd_node tracking the
   thesis excitation q_d = pi/2 sin(pi t) (Table 3.8, experiment 2) with gravity compensation, 10 s simulated.
   This process subscribes to /joint_states like any other node and reports what it received.
2. Real time: the same pair for 3 s of wall time at 1 kHz; the message rate this process saw.
Writes out/demo/joint6.png and the simulator's trajectory log out/demo/lockstep.npz.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context

from irb_common.observer import Observer
from irb_common.processes import NodeProcess

AMPLITUDE, OMEGA = math.pi / 2, math.pi
TRUE_PLANT = {'cable.enabled': True, 'noise.position_std': 1e-5, 'noise.velocity_std': 1e-3,
              'noise.position_resolution': 1e-6, 'seed': 1}
CONTROLLER = {'reference.type': 'sine', 'reference.amplitude': AMPLITUDE, 'reference.omega': OMEGA,
              'gravity_compensation': True, 'kp': 400.0, 'kd': 40.0}


def run_pair(observer: Observer, out: Path, sim_parameters: dict, domain_id: int, wall_limit: float,
             name: str) -> NodeProcess:
    sim = NodeProcess('sim_node', sim_parameters, domain_id=domain_id, log_path=out / f'{name}-sim.log')
    controller = NodeProcess('pd_node', CONTROLLER, domain_id=domain_id, log_path=out / f'{name}-pd.log')
    try:
        deadline = time.monotonic() + wall_limit
        while sim.running() and time.monotonic() < deadline:
            observer.spin_for(0.05)
    finally:
        controller.stop()
        observer.spin_for(0.2)
        sim.stop()
    return sim


def report_lockstep(observer: Observer, sim: NodeProcess, out: Path) -> None:
    states = observer.states
    if not states:
        raise SystemExit(f'demo: no /joint_states received; sim_node said:\n{sim.output()}')
    t = np.array([s.stamp_ns for s in states]) * 1e-9
    q = np.array([s.position[5] for s in states])
    qd = np.array([s.velocity[5] for s in states])
    u = np.array([s.effort[5] for s in states])
    reference = AMPLITUDE * np.sin(OMEGA * t)
    error = q - reference
    settled = t > 1.0
    speed = re.search(r'\(([\d.]+)x real time', sim.output())
    print('Lockstep run (deterministic; sim_node waits for each command):')
    repeats = len(t) - len(np.unique(t))
    print(f'  /joint_states received here : {len(states)} messages ({repeats} start-up handshake repeats of t = 0), '
          f't = {t[0]:.3f} .. {t[-1]:.3f} s simulated')
    print(f'  joints                      : {", ".join(states[0].name)} (joint_1..5 held)')
    print(f'  speed                       : {speed.group(1) if speed else "?"}x real time')
    print(f'  joint_6 position            : {q.min():+.4f} .. {q.max():+.4f} rad  (reference +-{AMPLITUDE:.4f})')
    print(f'  joint_6 velocity            : {qd.min():+.4f} .. {qd.max():+.4f} rad/s')
    print(f'  joint_6 applied effort      : {u.min():+.2f} .. {u.max():+.2f} N m')
    print(f'  PD tracking error after 1 s : RMS {np.sqrt(np.mean(error[settled] ** 2)):.2e} rad, '
          f'max {np.max(np.abs(error[settled])):.2e} rad')
    plot(t, q, reference, u, out / 'joint6.png')


def plot(t: np.ndarray, q: np.ndarray, reference: np.ndarray, u: np.ndarray, path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(t, reference, 'k--', lw=1, label='reference $q_d$')
    axes[0].plot(t, q, lw=1, label='measured $q_6$')
    axes[0].set_ylabel('position [rad]')
    axes[0].legend(loc='upper right')
    axes[1].plot(t, q - reference, lw=1)
    axes[1].set_ylabel('error $q_6 - q_d$ [rad]')
    axes[2].plot(t, u, lw=1)
    axes[2].set_ylabel('effort [N m]')
    axes[2].set_xlabel('simulated time [s]')
    fig.suptitle('IRB 140 joint 6 (simulated, cable tube + sensor noise), PD + gravity on pi/2 sin(pi t)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, default=Path('out/demo'), help='output folder (default out/demo)')
    parser.add_argument('--duration', type=float, default=10.0, help='simulated seconds of the lockstep run [s]')
    parser.add_argument('--domain-id', type=int, default=95,
                        help='ROS_DOMAIN_ID to run on (default 95, outside the test range 1-89)')
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id)
    observer = Observer(context)
    try:
        print(f'Starting sim_node + pd_node on ROS_DOMAIN_ID {args.domain_id} (logs in {args.out}) ...',
              flush=True)
        sim = run_pair(observer, args.out, {'mode': 'lockstep', 'duration': args.duration,
                                            'trajectory_log': str(args.out / 'lockstep.npz'), **TRUE_PLANT},
                       args.domain_id, wall_limit=args.duration * 5 + 30, name='lockstep')
        report_lockstep(observer, sim, args.out)
        observer.states.clear()
        print('\nReal-time run (1 kHz wall-clock timer), 3 s ...', flush=True)
        run_pair(observer, args.out, {'mode': 'realtime', **TRUE_PLANT}, args.domain_id, wall_limit=4.0,
                 name='realtime')
        received = [s.received for s in observer.states]
        if len(received) > 1:
            window = [r for r in received if r > received[0] + 0.5]
            if len(window) > 1:
                rate = (len(window) - 1) / (window[-1] - window[0])
                print(f'  /joint_states rate seen here: {rate:.1f} messages/s (configured 1000)')
        print(f'\nPlot: {args.out / "joint6.png"}   trajectory log: {args.out / "lockstep.npz"}')
    finally:
        observer.close()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
