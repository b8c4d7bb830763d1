"""Monte-Carlo robustness of a whole-arm controller: N random model errors x payloads x cycles (ROS-free).

Sample s draws one model error for the controller's model (the true arm's standard parameters, each link's ten
inertial parameters by one common factor, so that the link stays a rigid body, and each drive parameter by its
own factor, every factor exp(model_error z), z standard normal, drawn from the seed sequence (seed, s)); that model
then runs every cycle (irb_control.arm_scenarios) with every payload factor (the part picked, or for grinding the
grinder, its mass and inertia times the factor; the controller is told that load, as a user enters the part's
load data), with the simulator's noise seeded by (seed, s) too. One task is one (sample, cycle, payload) run, so
a grid spreads over local processes or a cluster (irb_control.engine) and gives the same numbers either way.
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from irb_control.arm_scenarios import CYCLE_KINDS, CYCLES, Cycle, build_cycle, controller_factory, run_cycle
from irb_control.engine import grid_executor
from irb_model.arm import ArmModel, LoadData
from irb_model.errors import InputError
from irb_model.regressor import LINK_PARAMETERS, StandardModel
from irb_model.robots import load_robot

TARGET_RMS = {'pick_and_place': 1e-4, 'grinding': 5e-4}  # m: the comparison's targets (docs/arm_control.md)


@dataclass(frozen=True)
class RobustnessSpec:
    """What the study runs: `samples` model errors of relative size `model_error` (the standard deviation of the
    log of each factor) for `robot` (an arm_scenarios.CYCLES key) in the cycles `kinds` with the payload factors
    `payloads`, under `controller` (an arm_scenarios.CONTROLLERS name whose model is the identified one)."""

    robot: str = 'irb140'
    kinds: tuple[str, ...] = ('pick_and_place',)
    samples: int = 20
    payloads: tuple[float, ...] = (0.5, 1.0, 1.5)
    model_error: float = 0.2
    controller: str = 'pbrc-identified'
    seed: int = 1

    def __post_init__(self) -> None:
        if self.robot not in CYCLES:
            raise InputError(f'unknown robot {self.robot!r}; choose one of {", ".join(CYCLES)}')
        unknown = [k for k in self.kinds if k not in CYCLE_KINDS]
        if unknown or not self.kinds:
            raise InputError(f'cycles must be some of {", ".join(CYCLE_KINDS)}, got {", ".join(self.kinds)}')
        if self.samples < 1:
            raise InputError(f'the study needs at least 1 sample, got {self.samples}')
        if not self.payloads or not all(math.isfinite(f) and 0.0 <= f <= 3.0 for f in self.payloads):
            raise InputError(f'payload factors must be in [0, 3], got {self.payloads}')
        if not (math.isfinite(self.model_error) and 0.0 <= self.model_error <= 1.0):
            raise InputError(f'model_error must be in [0, 1] (the log factors\' standard deviation), got '
                             f'{self.model_error}')
        if not self.controller.startswith('pbrc-identified') and self.controller not in (
                'computed-torque', 'pd-equal', 'pd-stiff'):
            raise InputError(f'the study varies the controller\'s model: choose pbrc-identified, computed-torque, '
                             f'pd-equal or pd-stiff, got {self.controller!r}')

    def tasks(self) -> list[tuple[int, str, float]]:
        """(sample, cycle, payload factor) of every run, in the table's order."""
        return [(s, kind, factor) for kind in self.kinds for factor in self.payloads for s in range(self.samples)]


@dataclass(frozen=True)
class SampleResult:
    sample: int
    kind: str
    payload: float  # the payload factor
    max_path_error: float  # m, the tool during motion
    rms_path_error: float  # m
    torque_ratio: float  # max |u_j| / limit_j
    lost_at: float | None  # s, the part lost (None: held, or none carried)
    model_change: float  # the largest relative change of a link mass in this sample's model


def perturbed(arm: ArmModel, model_error: float, rng: np.random.Generator) -> tuple[ArmModel, float]:
    """The arm with its standard parameters scaled by random factors (module docstring), and the largest relative
    change of a link's mass."""
    standard = StandardModel(arm)
    values = standard.values().copy()
    per_link = len(LINK_PARAMETERS)
    link_factors = np.exp(model_error * rng.standard_normal(standard.n))
    values[:per_link * standard.n] *= np.repeat(link_factors, per_link)
    rest = len(values) - per_link * standard.n
    values[per_link * standard.n:] *= np.exp(model_error * rng.standard_normal(rest))
    return standard.arm_with(values), float(np.max(np.abs(link_factors - 1.0)))


def scaled_load(load: LoadData | None, factor: float) -> LoadData | None:
    """`load` with its mass and inertia times `factor` (its centre of mass kept); None for no mass left."""
    if load is None or factor == 0.0:
        return None
    return replace(load, mass=load.mass * factor, inertia=tuple(factor * x for x in load.inertia))


def with_payload_factor(cycle: Cycle, factor: float) -> Cycle:
    """The cycle carrying its part (pick and place) or its grinder (grinding) scaled by `factor`."""
    if cycle.kind == 'pick_and_place':
        part = scaled_load(cycle.payload, factor)
        events = tuple((t, part if load is not None else None) for t, load in cycle.events)
        return replace(cycle, payload=part, events=events if part is not None else ())
    return replace(cycle, tool=scaled_load(cycle.tool, factor))


@functools.lru_cache(maxsize=8)
def _planned(robot: str, kind: str, seed: int) -> Cycle:
    """The planned cycle (planned once per process: every sample runs the same path)."""
    return build_cycle(robot, kind, load_robot(CYCLES[robot].robot), seed)


def run_sample(spec: RobustnessSpec, sample: int, kind: str, factor: float) -> SampleResult:
    """One run of the study (a grid task: everything it draws comes from (spec.seed, sample)); its own true arm,
    whose Pinocchio data no other task touches (a Dask worker runs tasks in threads)."""
    true_arm, cycle = load_robot(CYCLES[spec.robot].robot), _planned(spec.robot, kind, spec.seed)
    model_rng, noise_seed = (np.random.default_rng(s) for s in np.random.SeedSequence([spec.seed, sample]).spawn(2))
    model, change = perturbed(true_arm, spec.model_error, model_rng)
    cycle = with_payload_factor(cycle, factor)
    seed = int(noise_seed.integers(2**31))
    result = run_cycle(cycle, controller_factory(spec.controller, cycle, true_arm, model), true_arm, seed)
    return SampleResult(sample, kind, factor, result.max_path_error, result.rms_path_error, result.torque_ratio,
                        result.lost_at, change)


def run_study(spec: RobustnessSpec, jobs: int = 2, scheduler: str | None = None,
              progress=None) -> list[SampleResult]:  # noqa: ANN001 - a callable(done, total) or None
    """Every task of `spec` on local processes or the Dask cluster at `scheduler` (irb_control.engine), in
    spec.tasks()'s order."""
    tasks = spec.tasks()
    with grid_executor(jobs, scheduler) as pool:
        futures = [pool.submit(run_sample, spec, *task) for task in tasks]
        results = []
        for done, future in enumerate(futures, start=1):
            results.append(future.result())
            if progress is not None:
                progress(done, len(tasks))
    return results


def summary_rows(spec: RobustnessSpec, results: list[SampleResult]) -> list[tuple]:
    """Per (cycle, payload factor): runs, median / 95th percentile / largest path RMS [m], the largest path
    error [m], the share within the comparison's target, the parts lost, the largest torque / limit."""
    rows = []
    for kind in spec.kinds:
        for factor in spec.payloads:
            group = [r for r in results if r.kind == kind and r.payload == factor]
            rms = np.array([r.rms_path_error for r in group])
            within = float(np.mean(rms <= TARGET_RMS[kind]))
            lost = sum(r.lost_at is not None for r in group)
            rows.append((kind, factor, len(group), float(np.median(rms)), float(np.percentile(rms, 95)),
                         float(rms.max()), max(r.max_path_error for r in group), within, lost,
                         max(r.torque_ratio for r in group)))
    return rows


def format_summary(spec: RobustnessSpec, results: list[SampleResult]) -> str:
    lines = [f'Monte-Carlo robustness: {spec.controller} on the {spec.robot}, {spec.samples} model errors '
             f'(each factor exp({spec.model_error:g} z)) x payload factors {", ".join(f"{f:g}" for f in spec.payloads)}'
             f' x {", ".join(spec.kinds)}; seed {spec.seed}',
             f'{"cycle":<15} {"payload":>7} {"runs":>5} {"RMS median":>11} {"RMS p95":>9} {"RMS max":>9} '
             f'{"path max":>9} {"within":>7} {"lost":>5} {"torque":>7}',
             f'{"":<15} {"x":>7} {"":>5} {"[mm]":>11} {"[mm]":>9} {"[mm]":>9} {"[mm]":>9} {"target":>7} {"":>5} '
             f'{"/limit":>7}', '-' * 92]
    for kind, factor, runs, median, p95, largest, path_max, within, lost, torque in summary_rows(spec, results):
        lines.append(f'{kind:<15} {factor:>7g} {runs:>5} {median * 1e3:>11.4f} {p95 * 1e3:>9.4f} '
                     f'{largest * 1e3:>9.4f} {path_max * 1e3:>9.4f} {within:>7.0%} {lost:>5} {torque:>7.2f}')
    targets = ', '.join(f'{kind} RMS <= {TARGET_RMS[kind] * 1e3:g} mm' for kind in spec.kinds)
    lines.append(f'(targets: {targets}; "within" is the share of the runs that meet it)')
    return '\n'.join(lines)


def write_results(results: list[SampleResult], path: Path) -> None:
    """One row per run (the histogram's data), written whole: a temporary file renamed over `path`."""
    partial = path.with_name(path.name + '.partial')
    with open(partial, 'w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(['sample', 'cycle', 'payload_factor', 'max_path_error_m', 'rms_path_error_m',
                         'torque_ratio', 'lost_at_s', 'model_change'])
        for r in results:
            writer.writerow([r.sample, r.kind, f'{r.payload:g}', f'{r.max_path_error:.9g}',
                             f'{r.rms_path_error:.9g}', f'{r.torque_ratio:.6g}',
                             '' if r.lost_at is None else f'{r.lost_at:.4f}', f'{r.model_change:.6g}'])
    partial.replace(path)


def plot_histogram(spec: RobustnessSpec, results: list[SampleResult], path: Path) -> Path:
    """The path RMS of every run, one histogram per (cycle, payload factor), the target marked."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(spec.kinds), figsize=(6.5 * len(spec.kinds), 4.0), squeeze=False)
    for axis, kind in zip(axes[0], spec.kinds, strict=True):
        values = [np.array([r.rms_path_error for r in results if r.kind == kind and r.payload == f]) * 1e3
                  for f in spec.payloads]
        every = np.concatenate(values)
        bins = np.linspace(0.0, max(float(every.max()), TARGET_RMS[kind] * 1e3) * 1.05, 25)
        for factor, group in zip(spec.payloads, values, strict=True):
            axis.hist(group, bins=bins, histtype='step', linewidth=1.5, label=f'payload x {factor:g}')
        axis.axvline(TARGET_RMS[kind] * 1e3, color='k', linestyle='--', linewidth=1, label='target')
        axis.set_xlabel('tool path error RMS during motion [mm]')
        axis.set_ylabel('runs')
        axis.set_title(f'{spec.robot} {kind.replace("_", " ")}: {spec.samples} model errors of {spec.model_error:g}')
        axis.legend(fontsize=8)
    figure.tight_layout()
    partial = path.with_name(path.stem + '.partial' + path.suffix)
    figure.savefig(partial, dpi=90)
    plt.close(figure)
    partial.replace(path)
    return path
