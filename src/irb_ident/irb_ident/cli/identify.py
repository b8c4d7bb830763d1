"""irb-identify: identify the joint-6 parameters of eq. 3.11 (thesis chapter 3), or the whole arm, from a bag."""

from __future__ import annotations

import argparse
import json
import math
import sys
from contextlib import ExitStack
from pathlib import Path

from irb_bags import read_joint_run
from irb_common.outputs import DIRECTORY, FILE, check_output, whole_output
from irb_ident.acceptance import AcceptancePolicy
from irb_ident.arm import pipeline as arm_cli
from irb_ident.thesis.identify import DEFAULT_LAMBDA, JointSignals, identify, judge
from irb_ident.thesis.report import finite_json, summary_table, write_report
from irb_model import JOINT_NAMES
from irb_model.errors import InputError
from irb_model.params import load_joint6_params, save_joint6_params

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

""" + '\n\n' + arm_cli.ARM_HELP + """

exit codes: 0 done; 2 bad input (missing/corrupt bag, bad option); 3 --out refused by the acceptance policy
(nothing written; the reasons are on stderr)."""

EXIT_REFUSED = arm_cli.EXIT_REFUSED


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
    p.add_argument('--model', choices=('joint6', 'arm'), default='joint6',
                   help='joint6: eq. 3.11 for one joint (default); arm: every joint of --robot')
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
    arm_cli.add_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    quiet = args.json

    def say(message: str) -> None:
        if not quiet:
            print(f'  {message} ...', file=sys.stderr, flush=True)

    if args.model == 'arm':
        try:
            return arm_cli.run(args)
        except (InputError, OSError) as error:
            print(f'irb-identify: {error}', file=sys.stderr)
            return 2
    try:
        if not (math.isfinite(args.lam) and args.lam > 0):
            raise InputError(f'--lambda must be > 0, got {args.lam}')
        if args.out is not None:
            check_output(args.out, FILE)
        if args.report is not None:
            check_output(args.report, DIRECTORY, replace_empty=True)
        say(f'reading {args.bag}')
        run = read_joint_run(args.bag, args.joint, run=args.run)
        signals = JointSignals.from_record(run.t, run.q, run.qd, run.u, args.segment)
        result = identify(signals, lam=args.lam, lowpass_hz=args.lowpass, with_theta2=not args.no_theta2,
                          progress=say)
        reference = load_joint6_params(args.reference) if args.reference else None
        previous = load_joint6_params(args.previous) if args.previous else None
        policy = AcceptancePolicy(args.max_condition, args.max_split_half, args.max_change)
        estimate, label, verdict = judge(result, args.estimate, previous, policy)
        write = args.out is not None and (verdict.accepted or args.force)
        with ExitStack() as outputs:  # --report and --out both or neither: renamed when both are complete
            if args.report:
                folder = outputs.enter_context(whole_output(args.report, DIRECTORY, replace_empty=True))
                files = write_report(result, folder, f'{args.bag.name} ({args.joint})')
                say(f'report: {len(files)} files in {args.report}')
            if write:
                forced = '' if verdict.accepted else f' FORCED, {verdict.summary()}'
                save_joint6_params(estimate, outputs.enter_context(whole_output(args.out, FILE)),
                                   comment=f'irb-identify {args.bag} ({label}{forced}); eq. 3.11 parameters')
    except (InputError, OSError) as error:
        print(f'irb-identify: {error}', file=sys.stderr)
        return 2
    acceptance = {'accepted': verdict.accepted, 'reasons': list(verdict.reasons), **verdict.figures}
    if args.json:
        print(json.dumps(finite_json({**result.as_json(), 'bag': str(args.bag), 'joint': args.joint,
                                  'acceptance': acceptance, 'written_estimate': label if write else None})))
    else:
        print(summary_table(result, reference))
        print(f'\nacceptance of {label}: {verdict.summary()}')
        if write:
            print(f'wrote {label} to {args.out}' + ('' if verdict.accepted else ' (forced)'))
    if args.out is not None and not write:
        print(f'irb-identify: {args.out} not written: {label} {verdict.summary()} (--force writes it anyway)',
              file=sys.stderr)
        return EXIT_REFUSED
    return 0


if __name__ == '__main__':
    sys.exit(main())
