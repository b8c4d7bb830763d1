"""irb-identify: identify the joint-6 parameters of eq. 3.11 (thesis chapter 3), or the whole arm, from a bag
(irb_ident.pipeline: bag -> estimate -> verdict -> file)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from contextlib import ExitStack
from pathlib import Path

import yaml

from irb_common.outputs import DIRECTORY, FILE, check_output, whole_output
from irb_ident.acceptance import AcceptancePolicy
from irb_ident.arm.estimators import ESTIMATORS
from irb_ident.arm.iv import LoopSpec
from irb_ident.arm.processing import VELOCITY_SOURCES, ProcessingOptions
from irb_ident.arm.report import headline
from irb_ident.pipeline import (
    ArmSpec,
    Joint6Spec,
    Outcome,
    assess_outcome,
    identify_bag,
    identify_payload_bag,
    write_outcome,
    write_outcome_report,
)
from irb_ident.thesis.identify import DEFAULT_LAMBDA
from irb_ident.thesis.report import summary_table
from irb_model import JOINT_NAMES
from irb_model.errors import InputError
from irb_model.params import Joint6Params, load_joint6_params

EXIT_REFUSED = 3

ARM_HELP = """\
--model arm identifies every joint of the arm of --robot (a name of irb-robot list, or a URDF): per link the
10 inertial parameters, per drive rotor inertia, viscous and Coulomb friction and an offset (--stribeck adds the
Stribeck excess), reduced to base parameters by QR. Processing: zero-phase low-pass of q (--cutoff; default
chosen by held-out error over time folds among 1, 2 and 4x the spectrum rule, 20x the bandwidth of q below which
99 % of its power lies, at most 0.4x the rate, with and without the resting rows; the report says which and why;
--cutoff-from spectrum takes the rule) and band-limited derivatives, the
torque lag removed (estimated within +-20 ms, or --lag), parallel decimation (--rate), rows of resting drives
dropped (--rest-speed). The velocity: the log's own where it has one that agrees with q and is the quieter
route, its lag removed, the acceleration from one differentiation of it (--velocity). Logs as they come: stamps
that jitter are resampled onto a uniform grid (positions and velocities by local quadratic fits, torques
linearly), gaps of more than 20 steps split the record into
segments (never bridged), a dead or stuck torque channel leaves its joint's rows out; each said in the warnings.
--holdout F or --validate BAG2 gives held-out torque RMSE per joint, always at one metric band (--metric-band,
default 20 Hz: the measured and the predicted torque compared through the same filters, q low-passed at twice
the band for the prediction), so that figures of other cut-offs, estimators and tools compare. --out writes a URDF
with the identified dynamics (from the physically consistent estimate) that load_robot and the controllers load.

Outputs: --out and --report are checked before the bag is read (--out: a file name in a writable directory, an
existing file is replaced; --report: a directory that does not exist yet, or an empty one) and each is written
under a temporary name and renamed when complete, so a failure (a full disk) leaves neither a partial file nor
a 0-byte URDF; the old --out stays as it was. A record too short to determine the base parameters (a
regressor of lower rank than their number after the filters' edges and decimation) is refused with that
cause."""


def _add_arm_arguments(parser: argparse.ArgumentParser) -> None:
    arm = parser.add_argument_group('whole arm (--model arm)')
    arm.add_argument('--robot', help='robot name (irb-robot list) or URDF path (required with --model arm)')
    arm.add_argument('--estimator', choices=ESTIMATORS, default='wls', help='base-parameter estimator (default wls)')
    arm.add_argument('--holdout', type=float, metavar='F', help='validate on the last fraction F of the record')
    arm.add_argument('--validate', type=Path, metavar='BAG2', help='validate on another bag')
    arm.add_argument('--stribeck', action='store_true', help='add a Stribeck column per drive (vs of the model)')
    arm.add_argument('--coupling', choices=('free', 'tied'), default='free',
                     help="a coupled wrist's paths (motor i into joint j): own rotor inertia and friction (free, "
                          "default) or the motor's own values (tied); no effect without coupling")
    arm.add_argument('--cutoff', type=float, metavar='HZ',
                     help='low-pass of q before differentiation (default: chosen, see --cutoff-from)')
    arm.add_argument('--cutoff-from', choices=('folds', 'spectrum'), default='folds',
                     help='without --cutoff: folds (default) tries 1, 2 and 4x the spectrum rule, each with and '
                          'without the resting rows, and keeps the one with the least held-out error over 3 time '
                          'folds of the training record at the metric band (slower: 9 more regressions); '
                          "spectrum: the rule's cut-off and --rest-speed as given")
    arm.add_argument('--rate', type=float, metavar='HZ', help='rate after parallel decimation (default 5x cutoff)')
    arm.add_argument('--metric-band', type=float, default=ProcessingOptions.metric_band_hz, metavar='HZ',
                     help='bandwidth the held-out errors are reported at, whatever --cutoff (default '
                          f'{ProcessingOptions.metric_band_hz:g} Hz, at most 0.2x the rate; FIGAROH reports at 100)')
    arm.add_argument('--lag', type=float, metavar='S', help='torque delay behind q [s] (default: estimated)')
    arm.add_argument('--velocity', choices=VELOCITY_SOURCES, default=ProcessingOptions.velocity,
                     help="qd from the log's velocity or from differentiating q (default auto: the logged one when "
                          'the log has one that agrees with q and is the quieter of the two)')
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


DESCRIPTION = """\
Reads /joint_states of JOINT from BAG (a rosbag2 MCAP directory from recorder_node or irb-excite), builds the
thesis's state-variable-filtered regression (eq. 3.12-3.17, lambda^2/(p^2 + 2 lambda p + lambda^2)), and prints
theta1 (least squares, eq. 3.18), theta2 (instrumental variables from the simulated model), a sign-constrained
least-squares estimate, sigma^2 (eq. 3.19), standard deviations, the regressor's condition number with a
persistent-excitation verdict, the verification fit and warnings (impossible signs, poor excitation).

The estimate --out would write is judged by the acceptance policy (irb_ident.acceptance): persistent
excitation (cond <= --max-condition), physical signs, split-half agreement (the two halves' estimates predict
the record within --max-split-half of ||y||) and, with --previous, plausibility against the model it replaces
(prediction change <= --max-change of ||y||). A refused estimate is not written unless --force.

Outputs are checked before the bag is read: --out must name a file in a writable directory (an existing file
is replaced), --report a directory that does not exist yet (or is empty). Each is written under a temporary
name beside it and renamed when complete: a failure (a full disk) leaves no partial or empty file.

""" + '\n\n' + ARM_HELP + """

exit codes: 0 done; 2 bad input (missing/corrupt bag, bad option); 3 --out refused by the acceptance policy
(nothing written; the reasons are on stderr)."""


def _segment(text: str | None) -> tuple[int | None, int | None]:
    if not text:
        return (None, None)
    try:
        start, _, stop = text.partition(':')
        return (int(start) if start else None, int(stop) if stop else None)
    except ValueError:
        raise argparse.ArgumentTypeError(f'segment must be START:STOP sample indices, got {text!r}') from None


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='irb-identify', description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('bag', type=Path, help='bag directory')
    p.add_argument('--model', choices=('joint6', 'arm', 'payload'), default='joint6',
                   help='joint6: eq. 3.11 for one joint (default); arm: every joint of --robot; payload: the part '
                        "carried at the flange, --robot being the arm's (identified) model without it; --out writes "
                        "pbrc_node's load-data parameters (a params file)")
    p.add_argument('--joint', choices=JOINT_NAMES, default='joint_6', help='joint to read (default joint_6)')
    p.add_argument('--run', type=int, default=None, metavar='K',
                   help='run K of a bag holding several (a simulator restarted during the recording; 0 = the '
                        'first; default the longest); --segment counts within it')
    p.add_argument('--segment', type=_segment, default=(None, None), metavar='A:B',
                   help='use samples A..B-1 only (thesis §3.3.2 N_start:N_stop)')
    p.add_argument('--lambda', dest='lam', type=float, default=DEFAULT_LAMBDA,
                   help=f'state-variable filter pole [rad/s] (default {DEFAULT_LAMBDA:g})')
    p.add_argument('--lowpass', type=float, metavar='HZ', help='zero-phase low-pass of q, q dot, u first [Hz]')
    p.add_argument('--estimate', choices=('theta2', 'theta1', 'bounded'), default='theta2',
                   help='estimate written by --out (default theta2; an unphysical one falls back to bounded)')
    p.add_argument('--no-theta2', action='store_true', help='skip the instrumental-variable estimate')
    p.add_argument('--json', action='store_true', help='print one JSON object instead of the table')
    p.add_argument('--out', type=Path, help='write the chosen estimate as the parameter YAML controllers load')
    p.add_argument('--report', type=Path, metavar='DIR', help='write PNG plots and summary.md to DIR')
    p.add_argument('--previous', type=Path, metavar='FILE',
                   help='the model the estimate would replace (YAML k1..ku): enables the plausibility check')
    p.add_argument('--force', action='store_true', help='write --out even when the acceptance policy refuses it')
    defaults = AcceptancePolicy()
    p.add_argument('--max-condition', type=float, default=defaults.max_condition, metavar='C',
                   help='persistent excitation: largest accepted regressor condition '
                        f'(default {defaults.max_condition:g})')
    p.add_argument('--max-split-half', type=float, default=defaults.max_split_half, metavar='F',
                   help='largest accepted split-half prediction difference, share of ||y|| '
                        f'(default {defaults.max_split_half:g})')
    p.add_argument('--max-change', type=float, default=defaults.max_change, metavar='F',
                   help='largest accepted prediction change against --previous, share of ||y|| '
                        f'(default {defaults.max_change:g})')
    p.add_argument('--reference', type=Path, help='true parameters (YAML) to show beside the estimates')
    _add_arm_arguments(p)
    return p


def _spec(args: argparse.Namespace) -> Joint6Spec | ArmSpec:
    """What the options ask identify_bag for (InputError, SignalError for a bad option)."""
    if args.model == 'joint6':
        if not (math.isfinite(args.lam) and args.lam > 0):
            raise InputError(f'--lambda must be > 0, got {args.lam}')
        return Joint6Spec(args.joint, args.lam, args.lowpass, not args.no_theta2, args.estimate)
    if not args.robot:
        raise InputError('--model arm needs --robot NAME|URDF')
    options = ProcessingOptions(cutoff_hz=args.cutoff, rate_hz=args.rate, rest_speed=args.rest_speed,
                                lag_s=args.lag, period_s=args.period, velocity=args.velocity,
                                metric_band_hz=args.metric_band)
    return ArmSpec(args.robot, args.estimator, args.holdout, args.validate, args.stribeck, args.coupling, options,
                   LoopSpec(args.trajectory, args.loop_bandwidth, args.loop_damping, args.loop_feedforward),
                   choose=args.cutoff_from == 'folds')


def _print_table(args: argparse.Namespace, outcome: Outcome, written: bool, reference: Joint6Params | None) -> None:
    """The readable answer: joint 6's summary table (beside `reference`), the arm's headline and tables."""
    verdict, result = outcome.verdict, outcome.result
    forced = '' if verdict is None or verdict.accepted else ' (forced)'
    if not outcome.is_arm:
        print(summary_table(result, reference))
        print(f'\nacceptance of {outcome.label}: {verdict.summary()}')
        if written:
            print(f'wrote {outcome.label} to {args.out}{forced}')
        return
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
        print(f'wrote the identified model to {args.out} (load_robot({str(args.out)!r})){forced}')


def _payload(args: argparse.Namespace, say) -> int:  # noqa: ANN001 - the progress callback
    """--model payload: the part's load data (irb_ident.arm.payload), printed, and with --out as a params file."""
    try:
        if not args.robot:
            raise InputError("--model payload needs --robot NAME|URDF: the arm's model without the part")
        if args.out is not None:
            check_output(args.out, FILE)
        say(f'reading {args.bag}')
        options = ProcessingOptions(cutoff_hz=args.cutoff, rate_hz=args.rate, rest_speed=args.rest_speed)
        found = identify_payload_bag(args.bag, args.robot, args.run, args.segment, options)
        if args.out is not None:
            with whole_output(args.out, FILE) as path:
                path.write_text(yaml.safe_dump({'pbrc_node': {'ros__parameters': found.parameters()}},
                                               default_flow_style=None))
    except (InputError, OSError) as error:
        print(f'irb-identify: {error}', file=sys.stderr)
        return 2
    print(json.dumps({**found.as_json(), 'bag': str(args.bag), 'out': None if args.out is None else str(args.out)})
          if args.json else found.summary())
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)

    def say(message: str) -> None:
        if not args.json:
            print(f'  {message} ...', file=sys.stderr, flush=True)

    if args.model == 'payload':
        return _payload(args, say)
    try:
        model = _spec(args)
        if args.out is not None:
            check_output(args.out, FILE)
        if args.report is not None:
            check_output(args.report, DIRECTORY, replace_empty=True)
        policy = AcceptancePolicy(args.max_condition, args.max_split_half, args.max_change)
        if isinstance(model, Joint6Spec):
            outcome = identify_bag(args.bag, model, args.run, args.segment, judge=False, progress=say)
            reference = load_joint6_params(args.reference) if args.reference else None
            previous = load_joint6_params(args.previous) if args.previous else None
            outcome = assess_outcome(outcome, previous, policy)
        else:  # the arm's estimate is judged for --out only
            reference = None
            judged = args.out is not None
            outcome = identify_bag(args.bag, model, args.run, args.segment, for_file=judged, judge=judged,
                                   policy=policy, progress=say)
        verdict = outcome.verdict
        written = args.out is not None and (verdict.accepted or args.force)
        with ExitStack() as outputs:  # --report and --out both or neither: renamed when both are complete
            if args.report:
                folder = outputs.enter_context(whole_output(args.report, DIRECTORY, replace_empty=True))
                files = write_outcome_report(outcome, folder)
                say(f'report: {len(files)} files in {args.report}')
            if written:
                write_outcome(outcome, outputs.enter_context(whole_output(args.out, FILE)), args.force)
    except (InputError, OSError) as error:
        print(f'irb-identify: {error}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(outcome.as_json(args.out if written else None)))
    else:
        _print_table(args, outcome, written, reference)
    if args.out is not None and not written:
        label = '' if outcome.is_arm else f'{outcome.label} '
        print(f'irb-identify: {args.out} not written: {label}{verdict.summary()} (--force writes it anyway)',
              file=sys.stderr)
        return EXIT_REFUSED
    return 0


if __name__ == '__main__':
    sys.exit(main())
