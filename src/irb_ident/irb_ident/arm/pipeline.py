"""`irb-identify BAG --model arm`: the whole-arm identification of irb_ident.arm.identify from the command line,
with its validation table, JSON, plots and the identified model file."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from irb_bags import read_arm_run
from irb_common.outputs import DIRECTORY, FILE, check_output, whole_output
from irb_ident.acceptance import AcceptancePolicy, Evidence, Verdict, assess
from irb_ident.arm.estimators import ESTIMATORS, consistent
from irb_ident.arm.identify import ArmIdentification, identify_arm, split
from irb_ident.arm.iv import ClosedLoop
from irb_ident.arm.processing import ArmSignals, ProcessingOptions, regression
from irb_ident.arm.trajectory_file import load_trajectory
from irb_ident.experiment import nominal_feedforward
from irb_ident.thesis.report import finite_json
from irb_model.arm import ArmModel
from irb_model.control import PdController
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters, StandardModel
from irb_model.robots import load_robot
from irb_model.urdf import with_dynamics

EXIT_REFUSED = 3
ARM_HELP = """\
--model arm identifies every joint of the arm of --robot (a name of irb-robot list, or a URDF): per link the
10 inertial parameters, per drive rotor inertia, viscous and Coulomb friction and an offset (--stribeck adds the
Stribeck excess), reduced to base parameters by QR. Processing: zero-phase low-pass of q (--cutoff, default 10x
the motion bandwidth) and band-limited derivatives, the torque lag removed (estimated within +-20 ms, or
--lag), parallel decimation (--rate), rows of resting drives dropped (--rest-speed). --holdout F or --validate
BAG2 gives held-out torque RMSE per joint. --out writes a URDF with the identified dynamics (from the physically
consistent estimate) that load_robot and the controllers load.

Outputs: --out and --report are checked before the bag is read (--out: a file name in a writable directory, an
existing file is replaced; --report: a directory that does not exist yet, or an empty one) and each is written
under a temporary name and renamed when complete, so a failure (a full disk) leaves neither a partial file nor
a 0-byte URDF; the old --out stays as it was. A record too short to determine the base parameters (a
regressor of lower rank than their number after the filters' edges and decimation) is refused with that
cause."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arm = parser.add_argument_group('whole arm (--model arm)')
    arm.add_argument('--robot', help='robot name (irb-robot list) or URDF path (required with --model arm)')
    arm.add_argument('--estimator', choices=ESTIMATORS, default='wls', help='base-parameter estimator (default wls)')
    arm.add_argument('--holdout', type=float, metavar='F', help='validate on the last fraction F of the record')
    arm.add_argument('--validate', type=Path, metavar='BAG2', help='validate on another bag')
    arm.add_argument('--stribeck', action='store_true', help='add a Stribeck column per drive (vs of the model)')
    arm.add_argument('--coupling', choices=('free', 'tied'), default='free',
                     help="a coupled wrist's paths (motor i into joint j): own rotor inertia and friction (free, "
                          "default) or the motor's own values (tied); no effect without coupling")
    arm.add_argument('--cutoff', type=float, metavar='HZ', help='low-pass of q before differentiation')
    arm.add_argument('--rate', type=float, metavar='HZ', help='rate after parallel decimation (default 5x cutoff)')
    arm.add_argument('--lag', type=float, metavar='S', help='torque delay behind q [s] (default: estimated)')
    arm.add_argument('--rest-speed', type=float, default=ProcessingOptions.rest_speed, metavar='RAD_S',
                     help=f'drop rows of drives slower than this (default {ProcessingOptions.rest_speed:g} rad/s)')
    arm.add_argument('--period', type=float, metavar='S', help='average over excitation periods of S seconds')
    arm.add_argument('--trajectory', type=Path, metavar='FILE',
                     help='--estimator iv: the excitation that ran (default BAG/excitation.yaml, which irb-excite '
                          'writes); its time 0 is the bag\'s first sample')
    arm.add_argument('--loop-bandwidth', type=float, default=5.0, metavar='HZ',
                     help='--estimator iv: the PD + gravity bandwidth that ran (irb-excite --bandwidth, default 5)')
    arm.add_argument('--loop-damping', type=float, default=1.0, help='--estimator iv: its damping ratio (default 1)')
    arm.add_argument('--loop-feedforward', action='store_true',
                     help='--estimator iv: the run added the nominal feed-forward (irb-excite --feedforward)')


def too_short(arm: ArmModel, signals: ArmSignals, options: ProcessingOptions | None, stribeck: bool,
              coupling: str, error: Exception) -> InputError:
    """The cause of a fit that failed on a rank-deficient regression (np.linalg's 'Matrix is not positive
    definite' in the consistent fit from a wild least-squares start): the rows and rank that the filters' edges
    and decimation leave of the record against the base parameters, which need rank = their number."""
    base = BaseParameters.of(StandardModel(arm, stribeck=stribeck, coupling=coupling))
    train = regression(signals, base, options or ProcessingOptions())
    rank = int(np.linalg.matrix_rank(train.w)) if len(train.y) else 0
    duration = len(signals) / signals.rate
    if rank >= base.count:
        return InputError(f'the fit failed ({error}) on {len(signals)} samples ({duration:.3g} s at '
                          f'{signals.rate:.6g} Hz, {len(train.y)} regression rows of rank {rank})')
    return InputError(f'the record is too short to identify {arm.name or "the arm"}: {len(signals)} samples '
                      f'({duration:.3g} s at {signals.rate:.6g} Hz) leave {len(train.y)} regression rows after the '
                      f'filters\' edges, decimation to {train.rate:.4g} Hz and the resting rows, of rank {rank}; '
                      f'the {base.count} base parameters need rank {base.count} (at least {base.count} rows of '
                      'moving joints; in practice several periods of a designed excitation: irb-excite --design)')


def _signals(bag: Path, joints: tuple[str, ...], run: int | None, segment) -> ArmSignals:
    record = read_arm_run(bag, joints, run=run, require_velocity=False)
    return ArmSignals.from_record(record.t, record.q, record.effort, joints, segment)


def write_arm_report(result: ArmIdentification, folder: Path, title: str) -> list[Path]:
    """Measured against predicted torque and the residual per joint (held-out rows when there are any), and
    summary.md with the tables; returns the files written."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    data = result.validation if result.validation is not None else result.train
    which = 'held out' if result.validation is not None else 'training'
    predicted = data.w @ result.estimate.theta
    joints = result.train_metrics.joints
    figure, axes = plt.subplots(len(joints), 2, figsize=(12, 2.0 * len(joints)), sharex=True, squeeze=False)
    metrics = result.validation_metrics or result.train_metrics
    for j, name in enumerate(joints):
        rows = data.joint == j
        axes[j, 0].plot(data.t[rows], data.y[rows], lw=0.8, label='measured')
        axes[j, 0].plot(data.t[rows], predicted[rows], lw=0.8, label='predicted')
        axes[j, 0].set_ylabel(f'{name} [N m]')
        axes[j, 1].plot(data.t[rows], data.y[rows] - predicted[rows], lw=0.6, color='tab:red')
        axes[j, 1].set_ylabel('residual [N m]')
        axes[j, 1].set_title(f'RMSE {metrics.rmse[j]:.3g} N m ({100 * metrics.rel_rmse[j]:.1f} %)', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(f'{title}: {which} torque, {result.estimate.estimator}', fontsize=9)
    axes[-1, 0].set_xlabel('t [s]')
    axes[-1, 1].set_xlabel('t [s]')
    figure.tight_layout()
    plot = folder / 'torque_prediction.png'
    figure.savefig(plot, dpi=110)
    plt.close(figure)
    summary = folder / 'summary.md'
    lines = [f'# {title}', '', f'estimator {result.estimate.estimator}; {result.base.count} base parameters of '
             f'{result.base.standard.p}; cond {result.condition:.3g} (normalised columns; raw '
             f'{result.condition_unscaled:.3g}); lag {1e3 * result.train.lag:.2f} ms; cut-off '
             f'{result.train.cutoff:.3g} Hz', '', '## Torque RMSE (relative: RMSE / RMS of the measured torque)', '',
             result.metrics_table(), '', '## Base parameters', '', '| # | value | std | rel. std | combines |',
             '|---|---|---|---|---|']
    for k, row in enumerate(result.base_table()):
        lines.append(f'| {k} | {row["value"]:.5g} | {row["std"]:.2g} | {100 * row["rel_std"]:.1f} % | '
                     f'{row["combines"]} |')
    if result.warnings:
        lines += ['', '## Warnings', ''] + [f'- {w}' for w in result.warnings]
    summary.write_text('\n'.join(lines) + '\n')
    return [plot, summary]


@dataclass(frozen=True)
class LoopSpec:
    """The closed loop an excitation bag was recorded under (irb-excite --trajectory): the trajectory file
    (None: BAG/excitation.yaml) and the PD + gravity of the robot's nominal model at `bandwidth` [Hz]."""

    trajectory: Path | None = None
    bandwidth: float = 5.0
    damping: float = 1.0
    feedforward: bool = False

    def closed_loop(self, arm: ArmModel, bag: Path, samples: int, rate: float, first: int = 0) -> ClosedLoop:
        """The loop on the grid of `samples` samples at `rate` from sample `first` of the bag."""
        path = self.trajectory or Path(bag) / 'excitation.yaml'
        if not path.is_file():
            raise InputError(f'--estimator iv needs the excitation that ran: no {path} (give --trajectory FILE)')
        trajectory = load_trajectory(path, arm, rate)
        t = (first + np.arange(samples)) / rate
        reference = trajectory.sample(t)
        feedforward = nominal_feedforward(arm, reference) if self.feedforward else None
        return ClosedLoop(PdController.from_bandwidth(arm, self.bandwidth, self.damping), t, reference, feedforward)


def identify_arm_bag(bag: Path, robot: str | Path | ArmModel, estimator: str = 'wls',
                     holdout: float | None = None, validate: Path | None = None, run: int | None = None,
                     segment: tuple[int | None, int | None] = (None, None), stribeck: bool = False,
                     options: ProcessingOptions | None = None, policy: AcceptancePolicy | None = None,
                     judge: bool = False, out: Path | None = None, force: bool = False,
                     progress: Callable[[str], None] | None = None, coupling: str = 'free',
                     loop: LoopSpec | None = None) -> tuple[ArmIdentification, Verdict | None, bool]:
    """Bag -> identification -> verdict -> URDF, for `irb-identify --model arm` and `ident_node` (model arm).

    Reads every joint of `robot` (a name, a URDF path or an ArmModel) from `bag` (run `run`, samples `segment`),
    identifies with `estimator`, validates on the last `holdout` of the record or on the bag `validate`. The
    acceptance `policy` (default the documented one) judges the model when `out` is given or `judge`: with `out`
    the physically consistent estimate (fitted for the file after an OLS/WLS run), else the estimate itself.
    `out` is written (a URDF with the identified dynamics) only when the verdict accepts it, or `force`, whole or
    not at all (irb_common.outputs; checked before the bag is read). Returns (identification, verdict or None,
    written). Errors raise InputError / SignalError / BagError / OSError (OutputError for `out`); a fit that a too
    short record breaks says so (too_short).
    """
    say = progress or (lambda message: None)
    if holdout is not None and validate is not None:
        raise InputError('give --holdout or --validate, not both')
    if out is not None:
        check_output(out, FILE)
    arm = robot if isinstance(robot, ArmModel) else load_robot(robot)
    say(f'reading {bag}')
    signals = _signals(bag, arm.joint_names, run, segment)
    validation = None
    if validate is not None:
        validation = _signals(validate, arm.joint_names, None, (None, None))
    elif holdout is not None:
        signals, validation = split(signals, holdout)
    closed = None
    if estimator == 'iv':
        closed = (loop or LoopSpec()).closed_loop(arm, bag, len(signals), signals.rate, segment[0] or 0)
    try:
        result = identify_arm(arm, signals, validation, estimator, stribeck, options, progress=say,
                              coupling=coupling, loop=closed)
        if out is None and not judge:
            return result, None, False
        chosen = result.estimate
        if out is not None and chosen.standard is None:
            say('fitting the physically consistent model for --out')
            chosen = consistent(result.train)
    except np.linalg.LinAlgError as error:
        raise too_short(arm, signals, options, stribeck, coupling, error) from None
    evidence = Evidence(result.base.names, chosen.theta, result.train.w, result.train.y)
    verdict = assess(evidence, None, policy or AcceptancePolicy())
    written = False
    if out is not None and (verdict.accepted or force):
        identified = result.base.standard.arm_with(chosen.standard)
        with whole_output(out, FILE) as temporary:
            temporary.write_text(with_dynamics(arm.urdf(), identified))
        written = True
    return result, verdict, written


def headline(result: ArmIdentification) -> str:
    """One line: robot, base parameters, estimator, samples, condition, torque lag, cut-off."""
    return (f'{result.arm.name}: {result.base.count} base parameters, estimator {result.estimate.estimator}, '
            f'{result.n_samples} samples; cond {result.condition:.3g} (normalised; raw '
            f'{result.condition_unscaled:.3g}); torque lag {1e3 * result.train.lag:.2f} ms; cut-off '
            f'{result.train.cutoff:.3g} Hz')


def run(args: argparse.Namespace) -> int:
    """irb-identify --model arm (errors raise InputError / BagError / OSError: the caller prints one line)."""
    def say(message: str) -> None:
        if not args.json:
            print(f'  {message} ...', file=sys.stderr, flush=True)

    if not args.robot:
        raise InputError('--model arm needs --robot NAME|URDF')
    if args.report is not None:
        check_output(args.report, DIRECTORY, replace_empty=True)  # before the work, as --out below
    options = ProcessingOptions(cutoff_hz=args.cutoff, rate_hz=args.rate, rest_speed=args.rest_speed,
                                lag_s=args.lag, period_s=args.period)
    policy = AcceptancePolicy(args.max_condition, args.max_split_half, args.max_change)
    with ExitStack() as outputs:  # --out and --report both or neither: renamed together when both are complete
        out = None if args.out is None else outputs.enter_context(whole_output(args.out, FILE))
        result, verdict, written = identify_arm_bag(
            args.bag, args.robot, args.estimator, args.holdout, args.validate, args.run, args.segment,
            args.stribeck, options, policy, out=out, force=args.force, progress=say, coupling=args.coupling,
            loop=LoopSpec(args.trajectory, args.loop_bandwidth, args.loop_damping, args.loop_feedforward))
        arm = result.arm
        if args.report:
            folder = outputs.enter_context(whole_output(args.report, DIRECTORY, replace_empty=True))
            files = write_arm_report(result, folder, f'{args.bag.name} ({arm.name})')
            say(f'report: {len(files)} files in {args.report}')
    acceptance = None if verdict is None else {'accepted': verdict.accepted, 'reasons': list(verdict.reasons),
                                               **verdict.figures}
    if args.json:
        print(json.dumps(finite_json({**result.as_json(), 'bag': str(args.bag), 'acceptance': acceptance,
                                  'out': str(args.out) if written else None})))
        return _refused(args, verdict, written)
    print(headline(result))
    print()
    print(result.metrics_table())
    print()
    width = max(len(n) for n in result.base.names)
    for row in result.base_table():
        print(f'{row["name"]:<{width}} {row["value"]:>12.5g} +- {row["std"]:<9.2g} ({100 * row["rel_std"]:5.1f} %)'
              f'   = {row["combines"]}')
    if result.base.unidentifiable():
        print(f'\nno effect on the torques (not identifiable): {", ".join(result.base.unidentifiable())}')
    if result.warnings:
        print('\nwarnings:\n' + '\n'.join(f'  - {w}' for w in result.warnings))
    if verdict is not None:
        print(f'\nacceptance of the model for --out: {verdict.summary()}')
    if written:
        print(f'wrote the identified model to {args.out} (load_robot({str(args.out)!r}))'
              + ('' if verdict.accepted else ' (forced)'))
    return _refused(args, verdict, written)


def _refused(args: argparse.Namespace, verdict: Verdict | None, written: bool) -> int:
    if verdict is None or written:
        return 0
    print(f'irb-identify: {args.out} not written: {verdict.summary()} (--force writes it anyway)', file=sys.stderr)
    return EXIT_REFUSED
