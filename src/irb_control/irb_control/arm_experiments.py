"""irb-experiments --arm: the whole-arm cycles (irb_control.arm_scenarios) for robots x cycles x controllers, with
the identified models made the way a user makes them, the table, results.csv and figures.

Each (robot, cycle) is one task: the cycle is planned once and every controller runs on it in the same process
(ROS-free: the PlantSimulator sim_node wraps and the laws pbrc_node and the baselines use, stepped in one loop
at 1 kHz with the simulator's noise); `jobs` tasks run at once. The identified model of a robot, unless given,
comes from `irb-excite --trajectory irb_ident/config/excitations/<robot>.yaml` (three periods, sensor and torque noise,
the nominal arm with Stribeck friction as the true plant) and `irb-identify --model arm --out`.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from irb_common.processes import find_executable, run_commands
from irb_control.arm_scenarios import (
    CONTROLLERS,
    CYCLES,
    STIFF_PD_BANDWIDTHS,
    CycleResult,
    build_cycle,
    controller_factory,
    run_cycle,
    stiff_pd_bandwidth,
)
from irb_control.engine import grid_executor, workers
from irb_model.errors import InputError
from irb_model.resources import config_path
from irb_model.robots import load_robot

TARGET_PICK_RMS = 1e-4  # m, IRB 140 pick and place with identified parameters
TARGET_GRIND_MAX = 5e-4  # m, IRB 4600 grinding under the process force


def identify_robot(robot: str, out: Path, seed: int = 1) -> Path:
    """The identified model of `robot` (CYCLES key) by the user's tools (module docstring), the excitation run's
    noise seeded by `seed` (so a rerun identifies the same model); reused when present."""
    description = CYCLES[robot].robot
    bag, model = out / f'excite-{robot}', out / f'{robot}-identified.urdf'
    if model.is_file():
        return model
    noise = ['--position-noise', '1e-5', '--velocity-noise', '1e-3', '--torque-noise', '0.05']
    steps = [[find_executable('irb-excite'), '--trajectory',
              str(config_path('irb_ident', f'excitations/{description}.yaml')), '--bag', str(bag), '--periods', '3',
              '--seed', str(seed), *noise],
             [find_executable('irb-identify'), '--model', 'arm', '--robot', description, str(bag), '--out', str(model)]]
    run_commands(steps[1:] if bag.exists() else steps)
    return model


def run_task(robot: str, kind: str, identified: str, controllers: tuple[str, ...], sweep: bool, seed: int
             ) -> tuple[list[CycleResult], list[tuple[float, float, float]]]:
    """One robot's cycle under every controller (and the stiff-PD sweep: (bandwidth, max, RMS path error))."""
    true_arm = load_robot(CYCLES[robot].robot)
    identified_arm = load_robot(identified)
    cycle = build_cycle(robot, kind, true_arm, seed)
    results = [run_cycle(cycle, controller_factory(name, cycle, true_arm, identified_arm), true_arm, seed)
               for name in controllers]
    swept = []
    if sweep:
        for bandwidth in STIFF_PD_BANDWIDTHS:
            result = run_cycle(cycle, controller_factory('pd-stiff', cycle, true_arm, identified_arm, bandwidth),
                               true_arm, seed)
            swept.append((bandwidth, result.max_path_error, result.rms_path_error))
    return results, swept


def run_arm_experiments(robots: list[str], kinds: list[str], identified: dict[str, Path], controllers: tuple[str, ...],
                        jobs: int, sweep: bool = False, seed: int = 1, scheduler: str | None = None
                        ) -> tuple[list[CycleResult], dict]:
    """Every (robot, cycle) task, `jobs` at a time on local processes or on the Dask cluster at `scheduler`
    (irb_control.engine), with a progress line per task."""
    started = time.monotonic()
    pairs = [(robot, kind) for robot in robots for kind in kinds]
    split = max(1, min(len(controllers), jobs // len(pairs)))  # fewer cycles than jobs: share out the controllers
    tasks = [(robot, kind, controllers[part::split], sweep and part == 0) for robot, kind in pairs
             for part in range(split)]
    results: list[CycleResult] = []
    sweeps: dict[tuple[str, str], list] = {}
    with grid_executor(jobs, scheduler) as pool:
        futures = [(task, pool.submit(run_task, task[0], task[1], str(identified[task[0]]), task[2], task[3], seed))
                   for task in tasks]
        for done, (task, future) in enumerate(futures, start=1):
            found, swept = future.result()
            results += found
            if task[3]:
                sweeps[task[:2]] = swept
            best = min(found, key=lambda r: r.rms_path_error)
            print(f'    [{done}/{len(tasks)}] {task[0]} {task[1]}: {", ".join(task[2])}; least path error RMS '
                  f'{best.rms_path_error * 1e3:.4f} mm ({best.controller}) ({time.monotonic() - started:.0f} s)',
                  flush=True)
    order = {name: k for k, name in enumerate(controllers)}
    results.sort(key=lambda r: (pairs.index((r.robot, r.kind)), order[r.controller]))
    return results, sweeps


def _lost(result: CycleResult) -> str:
    if result.kind != 'pick_and_place':
        return '-'
    return 'held' if result.lost_at is None else f'lost {result.lost_at:.2f} s'


def format_arm_table(results: list[CycleResult]) -> str:
    """One line per robot, cycle and controller: tool path error (mm) and joint error during motion, the torque
    peak against the limits, the payload, and each line's RMS against PBRC (identified) of the same cycle."""
    reference = {(r.robot, r.kind): r.rms_path_error for r in results if r.controller == 'pbrc-identified'}
    lines = [f'{"robot":<8} {"cycle":<15} {"controller":<16} {"path max":>9} {"RMS":>9}  {"joint max":>9} '
             f'{"torque":>6}  {"payload":<11} {"RMS/PBRC":>8}  note',
             f'{"":<8} {"":<15} {"":<16} {"[mm]":>9} {"[mm]":>9}  {"[rad]":>9} {"/limit":>6}', '-' * 112]
    for r in results:
        ratio = r.rms_path_error / reference[(r.robot, r.kind)] if (r.robot, r.kind) in reference else math.nan
        lines.append(f'{r.robot:<8} {r.kind:<15} {r.controller:<16} {r.max_path_error * 1e3:9.4f} '
                     f'{r.rms_path_error * 1e3:9.4f}  {r.max_joint_error:9.2e} {r.torque_ratio:6.2f}  {_lost(r):<11} '
                     f'{ratio:8.1f}  {r.note}')
    return '\n'.join(lines)


def verdicts(results: list[CycleResult]) -> list[str]:
    """The issue's targets, each met or missed, with the numbers."""
    found = {(r.robot, r.kind, r.controller): r for r in results}
    lines = []
    pick = found.get(('irb140', 'pick_and_place', 'pbrc-identified'))
    if pick is not None:
        rms = pick.rms_path_error
        lines.append(f'IRB 140 pick and place, PBRC identified: path RMS {rms * 1e3:.4f} mm (target <= '
                     f'{TARGET_PICK_RMS * 1e3:g} mm: {"met" if rms <= TARGET_PICK_RMS else "MISSED"})')
        for name, need in (('pd-equal', 10.0), ('pd-stiff', 1.0)):
            other = found.get(('irb140', 'pick_and_place', name))
            if other is not None:
                ratio = other.rms_path_error / rms
                lines.append(f'  {name}: {other.rms_path_error * 1e3:.4f} mm, {ratio:.1f}x PBRC\'s (target >= '
                             f'{need:g}x: {"met" if ratio >= need else "MISSED"})')
    grind = found.get(('irb4600', 'grinding', 'pbrc-identified'))
    if grind is not None:
        worst = grind.max_path_error
        lines.append(f'IRB 4600 grinding, PBRC identified: path max {worst * 1e3:.4f} mm (target < '
                     f'{TARGET_GRIND_MAX * 1e3:g} mm: {"met" if worst < TARGET_GRIND_MAX else "MISSED"})')
    return lines


def write_arm_csv(results: list[CycleResult], path: Path) -> None:
    with open(path, 'w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(['robot', 'cycle', 'controller', 'note', 'max_path_error_m', 'rms_path_error_m',
                         'max_joint_error_rad', 'torque_peak_over_limit', 'payload_lost_at_s'])
        for r in results:
            writer.writerow([r.robot, r.kind, r.controller, r.note, f'{r.max_path_error:.6e}',
                             f'{r.rms_path_error:.6e}', f'{r.max_joint_error:.6e}', f'{r.torque_ratio:.4f}',
                             '' if r.lost_at is None else f'{r.lost_at:.3f}'])


def format_sweeps(sweeps: dict, identified: dict[str, Path]) -> str:
    lines = []
    for (robot, kind), swept in sweeps.items():
        if not swept:
            continue
        chosen = stiff_pd_bandwidth(load_robot(str(identified[robot])))
        lines.append(f'stiff PD + gravity sweep, {robot} {kind} (chosen by the noise and sampling rule: '
                     f'{chosen:g} Hz):')
        lines += [f'  {bandwidth:5g} Hz: path max {worst * 1e3:9.4f} mm, RMS {rms * 1e3:9.4f} mm'
                  for bandwidth, worst, rms in swept]
    return '\n'.join(lines)


def plot_arm(results: list[CycleResult], out: Path) -> list[Path]:
    """Per robot and cycle: the tool's path error of every controller, and PBRC (identified)'s joint errors and
    torques against the limits; a summary of path error RMS per controller."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    written = []
    for robot, kind in dict.fromkeys((r.robot, r.kind) for r in results):
        group = [r for r in results if (r.robot, r.kind) == (robot, kind)]
        main = next((r for r in group if r.controller == 'pbrc-identified'), group[0])
        figure, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
        for r in group:
            axes[0].semilogy(r.run.t, np.maximum(r.path_error * 1e3, 1e-5), lw=0.8, label=r.controller)
        axes[0].set_ylabel('tool path error [mm]')
        axes[0].legend(fontsize=7, ncol=3)
        axes[0].set_title(f'{robot} {kind.replace("_", " ")}')
        for j in range(main.run.q.shape[1]):
            axes[1].plot(main.run.t, main.run.error[:, j] * 1e3, lw=0.8, label=f'joint_{j + 1}')
        axes[1].set_ylabel(f'{main.controller}: q - q_d [mrad]')
        axes[1].legend(fontsize=7, ncol=6)
        arm_limits = load_robot(CYCLES[robot].robot).limits['effort']
        for j in range(main.run.q.shape[1]):
            axes[2].plot(main.run.t, main.run.torque[:, j] / arm_limits[j], lw=0.8, label=f'joint_{j + 1}')
        axes[2].set_ylabel(f'{main.controller}: torque / limit')
        axes[2].set_xlabel('t [s]')
        axes[2].set_ylim(-1.05, 1.05)
        figure.tight_layout()
        path = out / f'arm_{robot}_{kind}.png'
        figure.savefig(path, dpi=90)
        plt.close(figure)
        written.append(path)
    figure, axis = plt.subplots(figsize=(11, 5))
    groups = list(dict.fromkeys((r.robot, r.kind) for r in results))
    names = list(dict.fromkeys(r.controller for r in results))
    width = 0.8 / max(1, len(names))
    found = {(r.robot, r.kind, r.controller): r for r in results}
    for k, name in enumerate(names):
        values = [found[(*g, name)].rms_path_error * 1e3 if (*g, name) in found else np.nan for g in groups]
        axis.bar(np.arange(len(groups)) + k * width, values, width, label=name)
    axis.set_yscale('log')
    axis.set_xticks(np.arange(len(groups)) + 0.4 - width / 2, [f'{r}\n{c.replace("_", " ")}' for r, c in groups])
    axis.set_ylabel('tool path error RMS during motion [mm]')
    axis.legend(fontsize=7, ncol=5)
    figure.tight_layout()
    path = out / 'arm_summary.png'
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return [*written, path]


def arm_main(args) -> int:  # noqa: ANN001 - irb-experiments' parsed arguments
    """irb-experiments --arm (arguments: irb_control.cli_experiments)."""
    robots = [r for r in args.robots.split(',') if r]
    kinds = [k for k in args.cycles.split(',') if k]
    controllers = tuple(c for c in args.controllers.split(',') if c)
    for name, known, what in ((robots, CYCLES, 'robot'), (controllers, CONTROLLERS, 'controller')):
        unknown = [x for x in name if x not in known]
        if unknown:
            raise SystemExit(f'irb-experiments: unknown {what} {", ".join(unknown)}; choose from {", ".join(known)}')
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.monte_carlo:  # the true arm's model with random errors: no identification
        return robustness_main(args, robots[0], kinds, controllers[0])
    identified: dict[str, Path] = {}
    for entry in args.identified_arm or []:
        robot, _, path = entry.partition('=')
        if robot not in CYCLES or not path:
            raise SystemExit(f'irb-experiments: --identified-arm takes ROBOT=URDF with ROBOT one of '
                             f'{", ".join(CYCLES)}, got {entry!r}')
        identified[robot] = Path(path)
    for robot in robots:
        if robot not in identified:
            print(f'identifying {robot}: irb-excite --trajectory '
                  f'irb_ident/config/excitations/{CYCLES[robot].robot}.yaml, '
                  'irb-identify --model arm', flush=True)
            try:
                identified[robot] = identify_robot(robot, out, args.seed)
            except RuntimeError as error:
                raise SystemExit(f'irb-experiments: {error}') from None
        print(f'    {robot}: identified model {identified[robot]}', flush=True)
    print(f'running {len(robots) * len(kinds)} cycles x {len(controllers)} controllers'
          f'{" + the stiff-PD sweep" if args.sweep else ""}, {workers(args.scheduler, args.jobs)} (ROS-free, '
          '1 kHz)', flush=True)
    try:
        results, sweeps = run_arm_experiments(robots, kinds, identified, controllers, args.jobs, args.sweep,
                                              args.seed, args.scheduler)
    except InputError as error:
        raise SystemExit(f'irb-experiments: {error}') from None
    text = '\n'.join([format_arm_table(results), '', *verdicts(results), format_sweeps(sweeps, identified)])
    print('\n' + text, flush=True)
    (out / 'table.txt').write_text(text + '\n')
    write_arm_csv(results, out / 'results.csv')
    if not args.no_plots:
        for path in plot_arm(results, out):
            print(f'    wrote {path}', flush=True)
    return 0


def robustness_main(args, robot: str, kinds: list[str], controller: str) -> int:  # noqa: ANN001 - parsed arguments
    """irb-experiments --arm --monte-carlo N: the study of irb_control.robustness, its table, CSV and histogram."""
    from irb_control.robustness import RobustnessSpec, format_summary, plot_histogram, run_study, write_results

    try:
        payloads = tuple(float(f) for f in args.payloads.split(',') if f)
        spec = RobustnessSpec(robot, tuple(kinds), args.monte_carlo, payloads, args.model_error, controller,
                              args.seed)
    except ValueError:
        raise SystemExit(f'irb-experiments: --payloads takes comma-separated numbers, got {args.payloads!r}') from None
    except InputError as error:
        raise SystemExit(f'irb-experiments: {error}') from None
    total = len(spec.tasks())
    print(f'running {total} runs ({spec.samples} model errors x {len(payloads)} payloads x {len(kinds)} cycles) of '
          f'{controller} on the {robot}, {workers(args.scheduler, args.jobs)} (ROS-free, 1 kHz)', flush=True)
    started = time.monotonic()
    step = max(1, total // 10)

    def progress(done: int, count: int) -> None:
        if done % step == 0 or done == count:
            print(f'    [{done}/{count}] ({time.monotonic() - started:.0f} s)', flush=True)

    try:
        results = run_study(spec, args.jobs, args.scheduler, progress)
    except InputError as error:
        raise SystemExit(f'irb-experiments: {error}') from None
    text = format_summary(spec, results)
    print('\n' + text, flush=True)
    (args.out / 'robustness.txt').write_text(text + '\n')
    write_results(results, args.out / 'robustness.csv')
    print(f'    wrote {args.out / "robustness.csv"}', flush=True)
    if not args.no_plots:
        print(f'    wrote {plot_histogram(spec, results, args.out / "robustness.png")}', flush=True)
    return 0
