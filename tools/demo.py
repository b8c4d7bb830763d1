"""make demo: the thesis redone in simulation over ROS 2, end to end.

1. Excitation and recording: sim_node (true plant: sensor and torque noise, seed 1), excitation_node (Fourier
   excitation, baseline PD loop) and recorder_node, composed in one process (lockstep), 20 s -> an MCAP bag.
2. Identification: ident_node's ~/estimate on that bag, the estimate applied to a running pbrc_node (apply_to).
3. Control: the thesis's chapter 4 (irb-experiments --set thesis): pbrc_node with the identified parameters
   (plus the known payload) tracks the Table 4.2 references pi/2 sin(w t), w = 0.1, 0.5, 1.5, 2.3 rad/s, for
   the e/m/t/b scenarios, eNFC and el5k5, against a PD + gravity baseline; the broom at 0.8 rad/s is lost
   without reference_node's limiter and held with it. Every case is sim_node + reference_node + pbrc_node
   (or pd_node) composed in one process over DDS, lockstep.
4. The whole arm (`--no-arm` skips it): the simulated IRB 140 excited along src/irb_ident/config/excitations/irb140.yaml
   (irb-excite, sensor and torque noise, 30 s), identified from that bag (irb-identify --model arm), then its
   pick-and-place cycle (5 kg part, irb_control/arm_scenarios.py) under PBRC with the identified model against
   computed torque and PD + gravity (equal gains, and stiff) with the same model (irb-experiments --arm).
Writes out/demo/{bags/, experiments/ (table.txt, results.csv, figures, runs/), arm/ (excitation bag,
identified URDF, table.txt, results.csv, figures)} and the node logs.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import yaml

from irb_common.processes import NodeProcess, find_executable
from irb_control.cli_experiments import TRUE_PLANT, report, run_experiments
from irb_control.experiments import thesis_cases
from irb_model import Joint6Params, load_joint6_params, save_joint6_params


def record_excitation(out: Path, domain_id: int, duration: float, true_plant: dict) -> Path:
    params = out / 'excitation.yaml'
    params.write_text(yaml.safe_dump({
        'sim_node': {'ros__parameters': {'mode': 'lockstep', 'duration': duration, 'seed': 1, **true_plant}},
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


ARM_CONTROLLERS = ('pbrc-identified', 'computed-torque', 'pd-equal', 'pd-stiff')


def whole_arm(out: Path, jobs: int) -> None:
    """Part 4 of the module docstring."""
    from irb_control.arm_experiments import (
        format_arm_table,
        identify_robot,
        plot_arm,
        run_arm_experiments,
        verdicts,
        write_arm_csv,
    )

    out.mkdir(parents=True, exist_ok=True)
    print('4/4 the whole IRB 140: irb-excite --trajectory irb_ident/config/excitations/irb140.yaml (30 s), '
          'irb-identify --model arm, then its pick-and-place cycle', flush=True)
    try:
        identified = identify_robot('irb140', out)
    except RuntimeError as error:
        raise SystemExit(f'demo: {error}') from None
    print(f'    identified {identified}', flush=True)
    results, _ = run_arm_experiments(['irb140'], ['pick_and_place'], {'irb140': identified}, ARM_CONTROLLERS, jobs)
    text = '\n'.join([format_arm_table(results), '', *verdicts(results)])
    print('\n' + text, flush=True)
    (out / 'table.txt').write_text(text + '\n')
    write_arm_csv(results, out / 'results.csv')
    for path in plot_arm(results, out):
        print(f'    wrote {path}', flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, default=Path('out/demo'), help='output folder (default out/demo)')
    parser.add_argument('--excitation-duration', type=float, default=20.0, help='recorded excitation [s]')
    parser.add_argument('--domain-id', type=int, default=95,
                        help='ROS_DOMAIN_ID (default 95; the experiments use it and the next one)')
    parser.add_argument('--jobs', type=int, default=2, help='experiment cases run at once (default 2)')
    parser.add_argument('--cable', action='store_true', help='add the cable-tube disturbance to the true plant')
    parser.add_argument('--no-arm', action='store_true', help='skip part 4 (the whole IRB 140)')
    args = parser.parse_args(argv)
    true_plant = {**TRUE_PLANT, 'cable.enabled': True} if args.cable else dict(TRUE_PLANT)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(args.domain_id)}
    started = time.monotonic()

    effects = 'sensor and torque noise' + (', cable tube' if args.cable else '')
    print(f'1/4 excitation: Fourier series, {args.excitation_duration:g} s, true plant with {effects}', flush=True)
    bag = record_excitation(out, args.domain_id, args.excitation_duration, true_plant)
    print(f'    recorded {bag}', flush=True)

    print('2/4 identification: ident_node ~/estimate, applied to pbrc_node', flush=True)
    controller = NodeProcess('pbrc_node', None, domain_id=args.domain_id, log_path=out / 'pbrc.log')
    ident = NodeProcess('ident_node', {'bag_path': str(bag), 'apply_to': 'pbrc_node'}, domain_id=args.domain_id,
                        log_path=out / 'ident.log')
    try:
        answer = subprocess.run([find_executable('irb_trigger'), '/ident_node/estimate', '--timeout', '60'],
                                env=env, capture_output=True, text=True, timeout=120)
        refused = answer.returncode != 0 and 'refused:' in answer.stdout
        if answer.returncode != 0 and not refused:
            raise SystemExit(f'demo: ~/estimate failed: {answer.stdout}{answer.stderr}\n{ident.output()}')
        print('    ' + answer.stdout.strip().replace('\n', '\n    '), flush=True)
        if not refused and not ident.wait_for_output('applied the estimate to pbrc_node', timeout=20):
            raise SystemExit(f'demo: the estimate did not reach pbrc_node:\n{ident.output()}')
    finally:
        ident.stop()
        controller.stop()  # the experiments compose their own controllers; two must never answer one simulator
    if refused:  # the acceptance policy kept the estimate away from pbrc_node: go on with what it holds
        print('    the acceptance policy refused the estimate; chapter 4 runs with the model pbrc_node holds '
              '(thesis Table 3.2)', flush=True)
        identified = load_joint6_params()
    else:
        theta = dict(re.findall(r'(k1|k2|k3|k4|ku) = ([-+\d.eE]+)', answer.stdout))
        identified = Joint6Params(*(float(theta[name]) for name in ('k1', 'k2', 'k3', 'k4', 'ku')))
    experiments = out / 'experiments'
    experiments.mkdir(exist_ok=True)
    save_joint6_params(identified, experiments / 'identified.yaml', f'identified by ident_node from {bag}')

    cases = thesis_cases()
    print(f'3/4 chapter 4: {len(cases)} cases over DDS (sim_node + reference_node + pbrc_node or pd_node, '
          f'lockstep), {args.jobs} at a time', flush=True)
    results = run_experiments(cases, identified, experiments, args.jobs, args.domain_id, true_plant=true_plant)
    report(results, experiments)
    if not args.no_arm:
        whole_arm(out / 'arm', args.jobs)
    print(f'Demo finished in {time.monotonic() - started:.0f} s. Files: {experiments}/ (table.txt, results.csv, '
          f'fig4_*.png, summary_pbrc_vs_pd.png), {bag}' + ('' if args.no_arm else f', {out / "arm"}/ (table.txt, '
          'results.csv, arm_*.png)'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
