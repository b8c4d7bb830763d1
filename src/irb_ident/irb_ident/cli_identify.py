"""irb-identify: identify the joint-6 parameters of eq. 3.11 from a recorded bag (thesis chapter 3)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from irb_ident.bags import BagError, read_joint_run
from irb_ident.identify import DEFAULT_LAMBDA, Identification, JointSignals, identify
from irb_ident.report import summary_table, write_report
from irb_model import JOINT_NAMES
from irb_model.params import Joint6Params, load_joint6_params, save_joint6_params

DESCRIPTION = """\
Reads /joint_states of JOINT from BAG (a rosbag2 MCAP directory from recorder_node or irb-excite), builds the
thesis's state-variable-filtered regression (eq. 3.12-3.17, lambda^2/(p^2 + 2 lambda p + lambda^2)), and prints
theta1 (least squares, eq. 3.18), theta2 (instrumental variables from the simulated model), a sign-constrained
least-squares estimate, sigma^2 (eq. 3.19), standard deviations, the regressor's condition number with a
persistent-excitation verdict, the verification fit and warnings (impossible signs, poor excitation)."""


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
    p.add_argument('--model', choices=('joint6',), default='joint6', help='model structure (eq. 3.11)')
    p.add_argument('--joint', choices=JOINT_NAMES, default='joint_6', help='joint to read (default joint_6)')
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
    p.add_argument('--reference', type=Path, help='true parameters (YAML) to show beside the estimates')
    return p


def chosen_estimate(result: Identification, which: str) -> tuple[Joint6Params, str]:
    """The estimate --out writes; an unphysical choice falls back to the sign-constrained one."""
    candidates = {'theta1': result.theta1, 'theta2': result.theta2, 'bounded': result.theta_bounded}
    label = which if candidates[which] is not None else 'theta1'
    estimate = candidates[label] or result.theta1
    if estimate.physical_problems() and result.theta_bounded is not None:
        return result.theta_bounded, f'{label} is unphysical ({"; ".join(estimate.physical_problems())}): bounded'
    return estimate, label


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    quiet = args.json

    def say(message: str) -> None:
        if not quiet:
            print(f'  {message} ...', file=sys.stderr, flush=True)

    try:
        if not (math.isfinite(args.lam) and args.lam > 0):
            raise ValueError(f'--lambda must be > 0, got {args.lam}')
        say(f'reading {args.bag}')
        run = read_joint_run(args.bag, args.joint)
        signals = JointSignals.from_record(run.t, run.q, run.qd, run.u, args.segment)
        result = identify(signals, lam=args.lam, lowpass_hz=args.lowpass, with_theta2=not args.no_theta2,
                          progress=say)
        reference = load_joint6_params(args.reference) if args.reference else None
        estimate, label = chosen_estimate(result, args.estimate)
        if args.out:
            save_joint6_params(estimate, args.out, comment=f'irb-identify {args.bag} ({label}); eq. 3.11 parameters')
        if args.report:
            files = write_report(result, args.report, f'{args.bag.name} ({args.joint})')
            say(f'report: {len(files)} files in {args.report}')
    except (ValueError, BagError, OSError) as error:
        print(f'irb-identify: {error}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(_finite({**result.as_json(), 'bag': str(args.bag), 'joint': args.joint,
                                  'written_estimate': label if args.out else None})))
    else:
        print(summary_table(result, reference))
        if args.out:
            print(f'\nwrote {label} to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
