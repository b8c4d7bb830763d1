"""make demo: the thesis redone in simulation over ROS 2, end to end.

1. Excitation and recording: sim_node (true plant: sensor and torque noise, seed 1), excitation_node (Fourier
   excitation, baseline PD loop) and recorder_node, composed in one process (lockstep), 20 s -> an MCAP bag.
2. Identification: ident_node's ~/estimate on that bag, the estimate applied to a running pbrc_node (apply_to).
3. Control: pbrc_node with the identified parameters tracks the thesis's Table 4.2 references pi/2 sin(w t),
   w = 0.1, 0.5, 1.5, 2.3 rad/s, composed with sim_node (lockstep) and excitation_node (the reference as one
   trajectory); max |q~| after the transient and RMS.
Writes out/demo/{bags/, tracking.png, tracking.csv} and the node logs.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from irb_common.processes import NodeProcess, find_executable

OMEGAS = (0.1, 0.5, 1.5, 2.3)  # thesis Table 4.2
# Sensor noise, encoder quantization and actuator noise. The cable tube is off here: its default 1 N m torque is
# an unmodelled disturbance that the thesis's low gains (K/ku = 3.4 N m s/rad, lambda1 = 2) cannot reject to
# better than about 0.1 rad, as `--cable` shows; the thesis robot's 2e-3 rad implies far smaller disturbances.
TRUE_PLANT = {'noise.position_std': 1e-5, 'noise.velocity_std': 1e-3, 'noise.position_resolution': 1e-6,
              'noise.torque_std': 0.05}
TRANSIENT = 10.0  # s of each tracking run left out of the statistics


def record_excitation(out: Path, domain_id: int, duration: float) -> Path:
    params = out / 'excitation.yaml'
    params.write_text(yaml.safe_dump({
        'sim_node': {'ros__parameters': {'mode': 'lockstep', 'duration': duration, 'seed': 1, **TRUE_PLANT}},
        'excitation_node': {'ros__parameters': {'excitation': 'fourier', 'autostart': True}},
        'recorder_node': {'ros__parameters': {'root': str(out / 'bags'), 'autostart': True}}}))
    run = NodeProcess('irb_compose', None, domain_id=domain_id, log_path=out / 'excitation.log',
                      extra_args=['sim_node', 'excitation_node', 'recorder_node', '--ros-args', '--params-file',
                                  str(params)])
    if run.wait(timeout=duration * 10 + 60) != 0:
        raise SystemExit(f'demo: the excitation run failed:\n{run.output()}')
    bags = sorted(p for p in (out / 'bags').iterdir() if (p / 'metadata.yaml').is_file())
    if not bags:
        raise SystemExit(f'demo: no bag was recorded:\n{run.output()}')
    return bags[-1]


def track(out: Path, domain_id: int, omega: float, duration: float, theta: dict[str, float]
          ) -> tuple[np.ndarray, np.ndarray, str]:
    """sim_node (lockstep) + excitation_node (the reference as one trajectory) + pbrc_node with `theta`,
    composed in one process; returns t, q - q_d and the simulator's speed line."""
    log = out / f'tracking-{omega:g}.npz'
    params = out / f'tracking-{omega:g}.yaml'
    params.write_text(yaml.safe_dump({
        'sim_node': {'ros__parameters': {'mode': 'lockstep', 'duration': duration, 'seed': 2,
                                         'trajectory_log': str(log), **TRUE_PLANT}},
        'excitation_node': {'ros__parameters': {'close_loop': False, 'autostart': True, 'omega': omega,
                                                'publish_mode': 'trajectory', 'duration': duration}},
        'pbrc_node': {'ros__parameters': {'reference_topic': '/excitation/reference', **theta}}}))
    run = NodeProcess('irb_compose', None, domain_id=domain_id, log_path=out / f'tracking-{omega:g}.log',
                      extra_args=['sim_node', 'excitation_node', 'pbrc_node', '--ros-args', '--params-file',
                                  str(params)])
    if run.wait(timeout=duration * 5 + 60) != 0:
        raise SystemExit(f'demo: tracking run at w = {omega} failed:\n{run.output()}')
    with np.load(log) as data:
        t, q = data['t'], data['q']
    speed = re.findall(r'\(([\d.]+)x real time', run.output())
    return t, q - (math.pi / 2) * np.sin(omega * t), speed[-1] if speed else '?'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, default=Path('out/demo'), help='output folder (default out/demo)')
    parser.add_argument('--excitation-duration', type=float, default=20.0, help='recorded excitation [s]')
    parser.add_argument('--tracking-duration', type=float, default=30.0, help='each tracking run [s]')
    parser.add_argument('--domain-id', type=int, default=95, help='ROS_DOMAIN_ID (default 95, outside the tests)')
    parser.add_argument('--cable', action='store_true', help='add the cable-tube disturbance to the true plant')
    args = parser.parse_args(argv)
    if args.cable:
        TRUE_PLANT['cable.enabled'] = True
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(args.domain_id)}

    effects = 'sensor and torque noise' + (', cable tube' if args.cable else '')
    print(f'1/3 excitation: Fourier series, {args.excitation_duration:g} s, true plant with {effects}', flush=True)
    bag = record_excitation(out, args.domain_id, args.excitation_duration)
    print(f'    recorded {bag}', flush=True)

    print('2/3 identification: ident_node ~/estimate, applied to pbrc_node', flush=True)
    controller = NodeProcess('pbrc_node', {'reference_topic': '/excitation/reference'}, domain_id=args.domain_id,
                             log_path=out / 'pbrc.log')
    ident = NodeProcess('ident_node', {'bag_path': str(bag), 'apply_to': 'pbrc_node'}, domain_id=args.domain_id,
                        log_path=out / 'ident.log')
    try:
        answer = subprocess.run([find_executable('irb_trigger'), '/ident_node/estimate', '--timeout', '60'],
                                env=env, capture_output=True, text=True, timeout=120)
        if answer.returncode != 0:
            raise SystemExit(f'demo: ~/estimate failed: {answer.stdout}{answer.stderr}\n{ident.output()}')
        print('    ' + answer.stdout.strip().replace('\n', '\n    '), flush=True)
        if not ident.wait_for_output('applied the estimate to pbrc_node', timeout=20):
            raise SystemExit(f'demo: the estimate did not reach pbrc_node:\n{ident.output()}')
        ident.stop()
        controller.stop()  # the tracking runs compose their own pbrc_node; two controllers must never answer
        theta = {name: float(value) for name, value in re.findall(r'(k1|k2|k3|k4|ku) = ([-+\d.eE]+)', answer.stdout)}

        print(f'3/3 tracking thesis Table 4.2 with pbrc_node (the identified parameters, thesis gains), '
              f'{args.tracking_duration:g} s each, composed with sim_node in lockstep', flush=True)
        rows, curves = [], {}
        for omega in OMEGAS:
            t, error, speed = track(out, args.domain_id, omega, args.tracking_duration, theta)
            settled = t > TRANSIENT
            rows.append((omega, float(np.max(np.abs(error[settled]))), float(np.sqrt(np.mean(error[settled] ** 2)))))
            curves[omega] = (t, error)
            print(f'    w = {omega:<4g} rad/s   max |q~| {rows[-1][1]:.2e} rad   RMS {rows[-1][2]:.2e} rad', flush=True)
    finally:
        controller.stop()
        ident.stop()
    with open(out / 'tracking.csv', 'w') as table:
        table.write('omega_rad_s,max_abs_error_rad,rms_error_rad\n')
        table.writelines(f'{w},{m:.6e},{r:.6e}\n' for w, m, r in rows)
    plot(curves, out / 'tracking.png')
    print(f'\nTracking after {TRANSIENT:g} s (thesis robot: about +-2e-3 rad at 0.1 rad/s); lockstep ran at '
          f'{speed}x real time.\nFiles: {out}/tracking.png, {out}/tracking.csv, {bag}')
    return 0


def plot(curves: dict[float, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(curves), 1, figsize=(9, 8), sharex=True)
    for ax, (omega, (t, error)) in zip(axes, curves.items(), strict=True):
        ax.plot(t, error, lw=0.8)
        ax.set_ylabel(f'q~ [rad]\nw = {omega:g}')
        ax.axvline(TRANSIENT, color='k', ls=':', lw=0.8)
    axes[-1].set_xlabel('simulated time [s]')
    fig.suptitle('pbrc_node with identified parameters, thesis Table 4.2 references (cf. thesis fig. 4.2-4.11)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
