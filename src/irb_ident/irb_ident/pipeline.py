"""One pipeline for both models, bag -> estimate -> verdict -> file (ROS-free): what irb-identify, ident_node and
the demo (through those two) run.

`identify_bag(bag, model)` reads the bag and identifies what `model` says:
- Joint6Spec: eq. 3.11 of one joint by the thesis's method (irb_ident.thesis.identify: the state-variable-filtered
  regression, theta1 / theta2 / bounded); the file is the YAML of k1..ku the controllers load;
- ArmSpec: every joint of a robot (irb_ident.arm.identify: processing, base parameters, one estimator, held-out
  validation); the file is a URDF with the identified dynamics, from the physically consistent estimate (fitted
  for the file after an OLS, WLS or IV run).
`assess_outcome` has the acceptance policy (irb_ident.acceptance) judge the estimate, against the model it would
replace when one is known; `write_outcome` writes the file only when the verdict accepts it (or forced), whole or
not at all (irb_common.outputs); `write_outcome_report` writes the plots and summary.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from irb_bags import read_arm_run, read_joint_run
from irb_common.outputs import FILE, whole_output
from irb_ident.acceptance import AcceptancePolicy, Evidence, Verdict, assess
from irb_ident.arm.estimators import Estimate, consistent
from irb_ident.arm.identify import ArmIdentification, change_evidence, identify_arm, split, too_short
from irb_ident.arm.iv import LoopSpec
from irb_ident.arm.payload import PayloadEstimate, identify_payload
from irb_ident.arm.processing import ArmSignals, ProcessingOptions
from irb_ident.arm.report import write_arm_report
from irb_ident.thesis.identify import DEFAULT_LAMBDA, Identification, JointSignals, chosen_estimate, identify, judge
from irb_ident.thesis.report import write_report
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.params import PARAMETER_NAMES, Joint6Params, save_joint6_params
from irb_model.robots import load_robot
from irb_model.urdf import with_dynamics

__all__ = ['ArmSpec', 'Joint6Spec', 'Outcome', 'assess_outcome', 'identify_bag', 'identify_payload_bag',
           'write_outcome', 'write_outcome_report']

Segment = tuple[int | None, int | None]


@dataclass(frozen=True)
class Joint6Spec:
    """Identify eq. 3.11 of `joint`: SVF pole `lam` [rad/s], an optional zero-phase low-pass first [Hz], theta2 (IV)
    or not; `estimate` names the one judged and written (theta2, theta1 or bounded; chosen_estimate)."""

    joint: str = 'joint_6'
    lam: float = DEFAULT_LAMBDA
    lowpass_hz: float | None = None
    with_theta2: bool = True
    estimate: str = 'theta2'


@dataclass(frozen=True)
class ArmSpec:
    """Identify every joint of `robot` (a name load_robot knows, a URDF path or an ArmModel) with `estimator`,
    validated on the last `holdout` of the record or on the bag `validate`; `stribeck`, `coupling`: the standard
    model's columns (irb_model.regressor.StandardModel); `options`: the processing (None: the defaults); `loop`:
    what ran, for the iv estimator (None: the bag's excitation.yaml under the default PD + gravity); `choose`:
    without a cut-off in `options`, choose it and the rest speed by held-out error on time folds (False: the
    spectrum rule's cut-off)."""

    robot: str | Path | ArmModel
    estimator: str = 'wls'
    holdout: float | None = None
    validate: Path | None = None
    stribeck: bool = False
    coupling: str = 'free'
    options: ProcessingOptions | None = None
    loop: LoopSpec | None = None
    choose: bool = True  # no cut-off given: chosen with the rest speed on time folds (identify.choose_processing)


@dataclass(frozen=True)
class Outcome:
    """What identify_bag found in `bag` for `model`: the identification `result`, the label of the estimate
    judged and written, the verdict on it (None until judged), joint 6's chosen estimate or the arm's estimate
    fitted for a file (None when none was asked for), and the bag's own warnings (a joint-6 run's)."""

    bag: Path
    model: Joint6Spec | ArmSpec
    result: Identification | ArmIdentification
    label: str
    verdict: Verdict | None = None
    estimate: Joint6Params | None = None
    fitted: Estimate | None = None
    warnings: tuple[str, ...] = ()

    @property
    def is_arm(self) -> bool:
        return isinstance(self.model, ArmSpec)

    @property
    def published(self) -> tuple[list[float], list[str]]:
        """The estimate as ident_node publishes it: values and their names (k1..ku; the arm's base parameters)."""
        if self.is_arm:
            return [float(v) for v in self.result.estimate.theta], list(self.result.base.names)
        return [float(v) for v in self.estimate.as_tuple()], list(PARAMETER_NAMES)

    def as_json(self, written: Path | None = None) -> dict:
        """The identification, the bag and the verdict as one JSON object (non-finite numbers as null); `written`:
        the file the estimate went to, if any."""
        verdict = self.verdict
        acceptance = None if verdict is None else {'accepted': verdict.accepted, 'reasons': list(verdict.reasons),
                                                   **verdict.figures}
        if self.is_arm:
            extra = {'acceptance': acceptance, 'out': None if written is None else str(written)}
        else:
            extra = {'joint': self.model.joint, 'acceptance': acceptance,
                     'written_estimate': None if written is None else self.label}
        return _finite({**self.result.as_json(), 'bag': str(self.bag), **extra})


def _finite(value):
    """`value` (nested dicts and lists) with non-finite floats as None: JSON has no inf or NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _arm_signals(bag: Path, joints: tuple[str, ...], run: int | None, segment: Segment) -> ArmSignals:
    record = read_arm_run(bag, joints, run=run, require_velocity=False)
    return ArmSignals.from_record(record.t, record.q, record.effort, joints, segment, qd=record.qd)


def identify_bag(bag: Path, model: Joint6Spec | ArmSpec, run: int | None = None, segment: Segment = (None, None),
                 for_file: bool = False, judge: bool = True, previous: Joint6Params | ArmModel | None = None,
                 policy: AcceptancePolicy | None = None, progress: Callable[[str], None] | None = None) -> Outcome:
    """Read run `run` of `bag` (default the longest), keep samples `segment` (start, stop), identify `model`,
    and with `judge` have the acceptance policy judge the estimate (assess_outcome, against `previous` when
    given). The arm's: with `for_file` the estimate judged is the one write_outcome writes (the consistent fit).
    Errors raise InputError (SignalError, BagError) or OSError; an arm's fit that a too short record breaks says
    so (irb_ident.arm.identify.too_short)."""
    say = progress or (lambda message: None)
    if isinstance(model, Joint6Spec):
        say(f'reading {bag}')
        record = read_joint_run(bag, model.joint, run=run)
        signals = JointSignals.from_record(record.t, record.q, record.qd, record.u, segment)
        result = identify(signals, lam=model.lam, lowpass_hz=model.lowpass_hz, with_theta2=model.with_theta2,
                          progress=say)
        estimate, label = chosen_estimate(result, model.estimate)
        outcome = Outcome(bag, model, result, label, estimate=estimate, warnings=tuple(record.warnings))
    else:
        if model.holdout is not None and model.validate is not None:
            raise InputError('give --holdout or --validate, not both')
        arm = model.robot if isinstance(model.robot, ArmModel) else load_robot(model.robot)
        say(f'reading {bag}')
        signals = _arm_signals(bag, arm.joint_names, run, segment)
        validation = None
        if model.validate is not None:
            validation = _arm_signals(model.validate, arm.joint_names, None, (None, None))
        elif model.holdout is not None:
            signals, validation = split(signals, model.holdout)
        closed = None
        if model.estimator == 'iv':
            closed = (model.loop or LoopSpec()).closed_loop(arm, bag, len(signals), signals.rate, segment[0] or 0)
        try:
            result = identify_arm(arm, signals, validation, model.estimator, model.stribeck, model.options,
                                  progress=say, coupling=model.coupling, loop=closed, choose=model.choose)
            fitted = None
            if for_file:
                fitted = result.estimate
                if fitted.standard is None:
                    say('fitting the physically consistent model for --out')
                    fitted = consistent(result.train)
        except np.linalg.LinAlgError as error:
            raise too_short(arm, signals, model.options, model.stribeck, model.coupling, error) from None
        outcome = Outcome(bag, model, result, (fitted or result.estimate).estimator, fitted=fitted)
    return assess_outcome(outcome, previous, policy) if judge else outcome


def identify_payload_bag(bag: Path, robot: str | Path | ArmModel, run: int | None = None,
                         segment: Segment = (None, None), options: ProcessingOptions | None = None,
                         frame: str = 'flange') -> PayloadEstimate:
    """The part carried at `frame` in run `run` of `bag` (samples `segment`), `robot` being the arm's model
    without it (irb_ident.arm.payload)."""
    arm = robot if isinstance(robot, ArmModel) else load_robot(robot)
    return identify_payload(arm, _arm_signals(bag, arm.joint_names, run, segment), frame, options)


def assess_outcome(outcome: Outcome, previous: Joint6Params | ArmModel | None = None,
                   policy: AcceptancePolicy | None = None) -> Outcome:
    """`outcome` with the acceptance policy's verdict (irb_ident.acceptance; default policy when None).
    Joint 6: the chosen estimate, checks 1-4 (check 4 against `previous`, k1..ku). The arm: the estimate a file
    holds (the fitted one, else the estimator's) on checks 1-3; when they pass and `previous` (the model it would
    replace) is known, check 4 per joint on the estimator's predictions against it (change_evidence: the
    consistent fit of the same data predicts like them)."""
    policy = policy or AcceptancePolicy()
    result = outcome.result
    if not outcome.is_arm:
        _, _, verdict = judge(result, outcome.model.estimate, previous, policy)
    else:
        judged = outcome.fitted or result.estimate
        verdict = assess(Evidence(result.base.names, judged.theta, result.train.w, result.train.y), None, policy)
        if previous is not None and verdict.accepted:
            verdict = assess(*change_evidence(result, result.estimate.theta, previous), policy)
    return Outcome(outcome.bag, outcome.model, result, outcome.label, verdict, outcome.estimate, outcome.fitted,
                   outcome.warnings)


def write_outcome(outcome: Outcome, path: Path, force: bool = False, by: str = 'irb-identify') -> bool:
    """Write the estimate of a judged `outcome` to `path` when its verdict accepts it, or `force`: joint 6's YAML
    of k1..ku (its comment names `by`, the bag, the estimate and a forced verdict), the arm's URDF with the
    identified dynamics (identify_bag with for_file). Whole or not at all (a temporary file renamed onto `path`).
    Returns whether it was written."""
    verdict = outcome.verdict
    if verdict is None:
        raise ValueError('write_outcome needs a judged outcome (identify_bag with judge, or assess_outcome)')
    if outcome.is_arm and outcome.fitted is None:
        raise ValueError('write_outcome needs the arm fitted for a file (identify_bag with for_file)')
    if not (verdict.accepted or force):
        return False
    with whole_output(path, FILE) as temporary:
        if outcome.is_arm:
            result = outcome.result
            identified = result.base.standard.arm_with(outcome.fitted.standard)
            temporary.write_text(with_dynamics(result.arm.urdf(), identified))
        else:
            forced = '' if verdict.accepted else f' FORCED, {verdict.summary()}'
            save_joint6_params(outcome.estimate, temporary,
                               comment=f'{by} {outcome.bag} ({outcome.label}{forced}); eq. 3.11 parameters')
    return True


def write_outcome_report(outcome: Outcome, folder: Path) -> list[Path]:
    """PNG plots and summary.md of `outcome` in `folder` (irb_ident.thesis.report, irb_ident.arm.report), titled
    by the bag and the joint or robot; returns the files written."""
    if outcome.is_arm:
        return write_arm_report(outcome.result, folder, f'{outcome.bag.name} ({outcome.result.arm.name})')
    return write_report(outcome.result, folder, f'{outcome.bag.name} ({outcome.model.joint})')
