"""irb-experiments: the thesis's chapter 4 in simulation over DDS, with the PD + gravity baseline.

Every case is one process, `irb_compose sim_node reference_node pbrc_node` (or `sim_node pd_node` for the
baseline), lockstep, on its own ROS_DOMAIN_ID; `--jobs` of them run at once. The simulator's trajectory log
gives the true q; the reference is pi/2 sin(omega_eff t) with omega_eff what reference_node's limiter logged.

--arm runs the whole-arm cycles instead (pick and place, grinding; irb_control/arm_experiments.py and
docs/arm_control.md): ROS-free, robots x cycles x controllers, each robot identified first unless
--identified-arm gives its model.
"""

from __future__ import annotations

import argparse
import csv
import math
import queue
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import yaml

from irb_common.processes import NodeProcess, find_executable, run_commands
from irb_control.arm_scenarios import CONTROLLERS, CYCLE_KINDS, CYCLES
from irb_control.experiments import (
    AMPLITUDE,
    CASE_SETS,
    TRANSIENT,
    Case,
    CaseResult,
    index_results,
    tracking_statistics,
)
from irb_model import PARAMETER_NAMES, Joint6Params, load_joint6_params

# The true plant of every case: sensor noise, encoder quantization and actuator noise, the payload held by
# friction (sim_node's grasp defaults). The cable tube is off: its 1 N m are beyond what the thesis gains reject.
TRUE_PLANT = {'noise.position_std': 1e-5, 'noise.velocity_std': 1e-3, 'noise.position_resolution': 1e-6,
              'noise.torque_std': 0.05}


def case_parameters(case: Case, theta_hat: Joint6Params, log: Path, seed: int, true_plant: dict
                    ) -> tuple[list[str], dict]:
    """The nodes and the --params-file content of one case."""
    sim = {'mode': 'lockstep', 'duration': case.duration, 'seed': seed, 'payload': case.payload,
           'trajectory_log': str(log), **true_plant}
    theta = {name: float(getattr(theta_hat, name)) for name in PARAMETER_NAMES}
    if case.controller == 'pd':
        kp, kd = case.pd_gains(theta_hat)
        pd = {'kp': kp, 'kd': kd, 'gravity_compensation': True, **theta, 'reference.type': 'sine',
              'reference.amplitude': AMPLITUDE, 'reference.omega': case.omega}
        return ['sim_node', 'pd_node'], {'sim_node': {'ros__parameters': sim}, 'pd_node': {'ros__parameters': pd}}
    gains = case.gains()
    reference = {'trajectory': 'sine', 'amplitude': AMPLITUDE, 'omega': case.omega, 'duration': case.duration,
                 'payload': case.payload, 'limits.enabled': case.limited}
    pbrc = {'lambda1': [gains.lambda1], 'lambda2': [gains.lambda2], 'K': [gains.K],  # one joint: lists of one
            'rho': case.robust_rho(theta_hat), 'friction_compensation': gains.friction_compensation, **theta}
    return ['sim_node', 'reference_node', 'pbrc_node'], {
        'sim_node': {'ros__parameters': sim}, 'reference_node': {'ros__parameters': reference},
        'pbrc_node': {'ros__parameters': pbrc}}


def run_case(case: Case, theta_hat: Joint6Params, runs: Path, domain_id: int, seed: int = 2,
             true_plant: dict | None = None) -> CaseResult:
    """One case over DDS; raises RuntimeError with the process output when it fails."""
    log = runs / f'{case.name}.npz'
    nodes, parameters = case_parameters(case, theta_hat, log, seed, TRUE_PLANT if true_plant is None else true_plant)
    params_file = runs / f'{case.name}.yaml'
    params_file.write_text(yaml.safe_dump(parameters))
    process = NodeProcess('irb_compose', None, domain_id=domain_id, log_path=runs / f'{case.name}.log',
                          extra_args=[*nodes, '--ros-args', '--params-file', str(params_file)])
    try:
        code = process.wait(timeout=case.duration * 5 + 60)
    except subprocess.TimeoutExpired:
        process.stop()
        raise RuntimeError(f'{case.name}: no result within {case.duration * 5 + 60:g} s:\n{process.output()}') from None
    output = process.output()
    process.stop()
    if code != 0 or not log.is_file():
        raise RuntimeError(f'{case.name}: exit code {code}:\n{output}')
    scale = re.findall(r'time_scale=([\d.]+)', output)
    if case.controller == 'pbrc' and not scale:
        raise RuntimeError(f'{case.name}: reference_node did not report its time scale:\n{output}')
    omega = case.omega / float(scale[-1]) if scale else case.omega
    speed = re.findall(r'\(([\d.]+)x real time', output)
    with np.load(log) as data:
        t, q, lost = data['t'], data['q'], data['payload_lost']
    max_error, rms_error = tracking_statistics(t, q, omega)
    return CaseResult(case, omega, max_error, rms_error, float(t[np.argmax(lost)]) if lost.any() else None,
                      float(speed[-1]) if speed else math.nan)


def identify_joint6_from_an_excitation(out: Path) -> Path:
    """Joint 6's k1..ku (a YAML file) when none are given: a 20 s Fourier excitation of the simulated joint with
    sensor and torque noise (irb-excite), identified by irb-identify (the same tools a user runs)."""
    bag, params = out / 'identification-bag', out / 'identified.yaml'
    steps = [[find_executable('irb-excite'), '--excitation', 'fourier', '--duration', '20', '--seed', '1',
              '--position-noise', '1e-5', '--velocity-noise', '1e-3', '--torque-noise', '0.05', '--out', str(bag)],
             [find_executable('irb-identify'), str(bag), '--out', str(params)]]
    try:
        run_commands(steps[1:] if bag.exists() else steps, timeout=300)
    except RuntimeError as error:
        raise SystemExit(f'irb-experiments: {error}') from None
    return params


def format_table(results: list[CaseResult]) -> str:
    """PBRC (the chosen parameters) against the PD + gravity baseline, per scenario and omega."""
    by_key = index_results(results)
    lines = [f'{"scenario":<9} {"omega":>5} {"omega_eff":>9}  {"params":<10} {"PBRC max|q~|":>12} {"RMS":>9}'
             f'  {"PD+g max|q~|":>12} {"RMS":>9} {"PD/PBRC":>8}  payload',
             '-' * 108]
    for r in sorted((r for r in results if r.case.controller == 'pbrc'),
                    key=lambda r: (r.case.parameters != 'identified', r.case.parameters, r.case.robust, r.case.omega,
                                   list('emtb').index(r.case.scenario[0]) if r.case.scenario in 'emtb' else 9,
                                   r.case.scenario, r.case.limited)):
        c = r.case
        baseline = None if c.limited else by_key.get((c.scenario, c.omega, 'pd', 'identified', False, False))
        pd_text = (f'{baseline.max_error:12.2e} {baseline.rms_error:9.2e} {baseline.max_error / r.max_error:8.1f}'
                   if baseline else f'{"":12} {"":9} {"":8}')
        held = 'held' if c.payload != 'empty' else '-'
        payload = f'lost at {r.lost_at:.1f} s' if r.lost_at is not None else held
        if baseline is not None and baseline.lost_at is not None:
            payload += f' (PD: lost at {baseline.lost_at:.1f} s)'
        scenario = c.scenario + (' lim' if c.limited else '') + (' rob' if c.robust else '')
        lines.append(f'{scenario:<9} {c.omega:5g} {r.effective_omega:9.4f}  {c.parameters:<10} {r.max_error:12.2e} '
                     f'{r.rms_error:9.2e}  {pd_text}  {payload}')
    return '\n'.join(lines)


def baseline_verdict(results: list[CaseResult]) -> tuple[bool, list[str]]:
    """Is PBRC (identified) below the PD baseline in every scenario where both ran? The failing cases."""
    pd = {(r.case.scenario, r.case.omega): r for r in results if r.case.controller == 'pd'}
    failures = [f'{r.case.name}: {r.max_error:.2e} >= PD {pd[(r.case.scenario, r.case.omega)].max_error:.2e}'
                for r in results if r.case.controller == 'pbrc' and r.case.parameters == 'identified'
                and not r.case.limited and not r.case.robust and (r.case.scenario, r.case.omega) in pd
                and r.max_error >= pd[(r.case.scenario, r.case.omega)].max_error]
    return not failures, failures


def write_csv(results: list[CaseResult], path: Path) -> None:
    with open(path, 'w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(['case', 'scenario', 'payload', 'omega_rad_s', 'omega_effective_rad_s', 'controller',
                         'parameters', 'limited', 'duration_s', 'max_abs_error_rad', 'rms_error_rad',
                         'payload_lost_at_s', 'real_time_factor'])
        for r in results:
            c = r.case
            writer.writerow([c.name, c.scenario, c.payload, c.omega, f'{r.effective_omega:.6f}', c.controller,
                             c.parameters, c.limited, c.duration, f'{r.max_error:.6e}', f'{r.rms_error:.6e}',
                             '' if r.lost_at is None else f'{r.lost_at:.3f}', f'{r.real_time_factor:.2f}'])


def run_experiments(cases: list[Case], identified_arm: Joint6Params, out: Path, jobs: int, domain_id: int,
                    seed: int = 2, true_arm: Joint6Params | None = None, true_plant: dict | None = None
                    ) -> list[CaseResult]:
    """Run the cases, `jobs` at a time (domain ids domain_id .. domain_id + jobs - 1), printing progress."""
    true_arm = true_arm or load_joint6_params()
    runs = out / 'runs'
    runs.mkdir(parents=True, exist_ok=True)
    domains: queue.Queue[int] = queue.Queue()
    for k in range(jobs):
        domains.put(domain_id + k)
    started = time.monotonic()
    done: list[CaseResult] = []

    def one(case: Case) -> CaseResult:
        domain = domains.get()
        try:
            result = run_case(case, case.theta_hat(true_arm, identified_arm), runs, domain, seed, true_plant)
        finally:
            domains.put(domain)
        done.append(result)
        lost = f', payload lost at {result.lost_at:.1f} s' if result.lost_at is not None else ''
        print(f'    [{len(done):>3}/{len(cases)}] {case.name:<38} max |q~| {result.max_error:.2e} rad, '
              f'RMS {result.rms_error:.2e} rad{lost} ({time.monotonic() - started:.0f} s)', flush=True)
        return result

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(one, cases))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='irb-experiments', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog='Scenarios, parameter sets and the baseline: see irb_control/experiments.py'
                                            ' and the README.')
    parser.add_argument('--set', choices=sorted(CASE_SETS), default='thesis',
                        help="'thesis': e/m/t/b x Table 4.2 with identified parameters, eNFC, el5k5, the PD "
                             "baseline, the broom at 0.8 rad/s with and without the limiter (44 cases); 'full': "
                             'also true, thesis-style and +-20 %% parameters, the latter also with the robust '
                             'term (140 cases)')
    parser.add_argument('--identified', type=Path,
                        help='identified arm parameters (irb-identify --out); default: identify them here from a '
                             '20 s simulated Fourier excitation')
    parser.add_argument('--only', default='', help='run only the cases whose name matches this regular expression')
    parser.add_argument('--out', type=Path, help='output folder (default out/experiments, with --arm '
                                                 'out/arm-experiments)')
    parser.add_argument('--jobs', type=int, default=2, help='cases run at once (default 2, one per core)')
    parser.add_argument('--domain-id', type=int, default=90, help='first ROS_DOMAIN_ID (default 90)')
    parser.add_argument('--seed', type=int, default=2, help='simulator seed of every case (noise)')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    arm = parser.add_argument_group('the whole arm (--arm): pick and place and grinding, irb_control/arm_scenarios.py')
    arm.add_argument('--arm', action='store_true', help='run the whole-arm cycles instead of chapter 4')
    arm.add_argument('--robots', default=','.join(CYCLES), help=f'comma-separated (default {",".join(CYCLES)})')
    arm.add_argument('--cycles', default=','.join(CYCLE_KINDS), help=f'comma-separated (default '
                                                                     f'{",".join(CYCLE_KINDS)})')
    arm.add_argument('--controllers', default=','.join(CONTROLLERS),
                     help='comma-separated (default all: ' + ', '.join(CONTROLLERS).replace('%', '%%') + ')')
    arm.add_argument('--identified-arm', action='append', metavar='ROBOT=URDF',
                     help='an identified model (irb-identify --model arm --out); default: identified here from '
                          'src/irb_ident/config/excitations/<robot>.yaml')
    arm.add_argument('--sweep', action='store_true', help='also run PD + gravity at every bandwidth of the sweep')
    arm.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                     help='run the tasks on this Dask distributed cluster (its workers have this workspace installed) '
                          'instead of --jobs local processes; the same seeds give the same results')
    study = parser.add_argument_group('Monte-Carlo robustness (--arm --monte-carlo N): irb_control/robustness.py')
    study.add_argument('--monte-carlo', type=int, metavar='N', default=0,
                       help='instead of the comparison: N random model errors x --payloads x --cycles of the first '
                            'of --robots under the first of --controllers (table, robustness.csv, histogram)')
    study.add_argument('--payloads', default='0.5,1,1.5',
                       help='payload factors: the part (pick and place) or the grinder, mass and inertia x factor, '
                            'in [0, 3] (default 0.5,1,1.5)')
    study.add_argument('--model-error', type=float, default=0.2,
                       help='the standard deviation of the log of each model factor, in [0, 1] (default 0.2)')
    args = parser.parse_args(argv)
    if not 1 <= args.jobs <= 8:
        parser.error('--jobs must be in [1, 8]')
    if not 0 <= args.domain_id <= 232 - args.jobs:
        parser.error('--domain-id must leave room for --jobs domains within [0, 232]')
    if args.arm:
        args.out = args.out or Path('out/arm-experiments')
        if not args.cycles or any(k not in CYCLE_KINDS for k in args.cycles.split(',')):
            parser.error(f'--cycles takes {", ".join(CYCLE_KINDS)}, got {args.cycles!r}')
        from irb_control.arm_experiments import arm_main
        return arm_main(args)
    args.out = args.out or Path('out/experiments')
    try:
        pattern = re.compile(args.only)
    except re.error as error:
        parser.error(f'--only: {error}')
    cases = [c for c in CASE_SETS[args.set]() if pattern.search(c.name)]
    if not cases:
        parser.error(f'no case matches --only {args.only!r}')
    args.out.mkdir(parents=True, exist_ok=True)
    identified_file = args.identified or identify_joint6_from_an_excitation(args.out)
    try:
        identified = load_joint6_params(identified_file)
    except (OSError, ValueError) as error:
        raise SystemExit(f'irb-experiments: cannot read {identified_file}: {error}') from None
    print(f'identified arm ({identified_file}): ' + ', '.join(f'{n} = {getattr(identified, n):.6g}'
                                                           for n in PARAMETER_NAMES), flush=True)
    print(f'running {len(cases)} cases over DDS, {args.jobs} at a time (lockstep, composed)', flush=True)
    try:
        results = run_experiments(cases, identified, args.out, args.jobs, args.domain_id, args.seed)
    except RuntimeError as error:
        raise SystemExit(f'irb-experiments: {error}') from None
    report(results, args.out, plots=not args.no_plots)
    return 0


def report(results: list[CaseResult], out: Path, plots: bool = True) -> bool:
    """Print and write the table (table.txt, results.csv), the verdict against the baseline, the figures."""
    table = format_table(results)
    ok, failures = baseline_verdict(results)
    compared = any(r.case.controller == 'pd' for r in results) and any(
        r.case.controller == 'pbrc' and r.case.parameters == 'identified' for r in results)
    verdict = ('(no PD baseline and identified PBRC pair in this selection)' if not compared else
               'PBRC (identified) is below the PD + gravity baseline in every scenario' if ok else
               'PBRC (identified) is NOT below the PD baseline in: ' + '; '.join(failures))
    text = (f'{table}\n\nmax |q~| and RMS after the first {TRANSIENT:g} s; PD/PBRC = ratio of the max errors.\n'
            f'{verdict}\n')
    print('\n' + text, flush=True)
    (out / 'table.txt').write_text(text)
    write_csv(results, out / 'results.csv')
    if plots:
        from irb_control.experiment_plots import plot_all
        for path in plot_all(results, out / 'runs', out):
            print(f'    wrote {path}', flush=True)
    return ok


if __name__ == '__main__':
    sys.exit(main())

