"""Whole-arm identification, end to end and ROS-free: record -> regression -> estimate -> validation -> model.

`identify_arm` runs irb_ident.arm.processing (filtering, lag, parallel decimation, resting rows) on the training
part, one estimator of irb_ident.arm.estimators, and the same processing (with the training's lag) on the
held-out part; metrics per joint are the torque RMSE [N m] and the relative RMSE (RMSE / RMS of the measured
torque) at the rate of the processed rows (`rate_hz`), held-out ones at one metric band (`validation_options`).
ArmIdentification.with_estimator gives another estimator's identification from the same regressions; too_short
explains a fit that a short record breaks; change_evidence is what the acceptance policy judges an identified arm
by against the model it would replace.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from irb_ident.acceptance import CONDITION_BAD, Evidence
from irb_ident.arm.estimators import POORLY_IDENTIFIED, Estimate, condition, estimate, realisation_problems
from irb_ident.arm.iv import ClosedLoop, instrumental
from irb_ident.arm.processing import ArmSignals, ProcessingOptions, Regression, SignalError, regression
from irb_ident.signals import CUTOFF_FACTOR, motion_cutoff
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters, StandardModel
from irb_model.torque_scale import MODEL_SHARE, scales

METRIC_SHARE = 0.2  # the metric band is at most this share of the record's rate (its q cut-off, twice the band,
# then stays at 0.4x the rate, as every cut-off)
SCALE_NOTE = 1.5  # a joint's measured torque this far (either way) from the nominal model's is said in the report


@dataclass(frozen=True)
class JointMetrics:
    """Per joint (in `joints` order): torque RMSE [N m] and RMSE / RMS of the measured torque; on rows at
    `rate_hz`, measured and predicted torque compared in the band `band_hz`."""

    joints: tuple[str, ...]
    rmse: tuple[float, ...]
    rel_rmse: tuple[float, ...]
    rate_hz: float
    rows: int
    band_hz: float = math.nan

    def as_json(self) -> dict:
        return {'joints': list(self.joints), 'rmse': list(self.rmse), 'rel_rmse': list(self.rel_rmse),
                'rate_hz': self.rate_hz, 'band_hz': self.band_hz, 'rows': self.rows}


def joint_metrics(data: Regression, theta: np.ndarray, joints: tuple[str, ...]) -> JointMetrics:
    rmse, relative = [], []
    residual = data.y - data.w @ theta
    for j in range(len(joints)):
        rows = data.joint == j
        if not np.any(rows):
            rmse.append(math.nan)
            relative.append(math.nan)
            continue
        error = float(np.sqrt(np.mean(residual[rows] ** 2)))
        scale = float(np.sqrt(np.mean(data.y[rows] ** 2)))
        rmse.append(error)
        relative.append(error / scale if scale > 0 else math.inf)
    return JointMetrics(joints, tuple(rmse), tuple(relative), data.rate, len(data.y), data.band)


CUTOFF_FACTORS = (1.0, 2.0, 4.0)  # candidate cut-offs: these multiples of the spectrum rule's (choose_processing)
FOLDS = 3  # time folds of the training record the candidates are judged on


@dataclass(frozen=True)
class ProcessingChoice:
    """What choose_processing chose: `options` (the cut-off and rest speed filled in) and per candidate
    (cut-off [Hz], rest speed [rad/s]) the RMS over the folds and joints of the fold's held-out relative RMSE at
    the metric band."""

    options: ProcessingOptions
    scores: dict[tuple[float, float], float]
    band: float

    def note(self) -> str:
        """One line for the report: what was chosen, against what, and why."""
        chosen = (self.options.cutoff_hz, self.options.rest_speed)
        if not self.scores:
            return (f'the record is too short for {FOLDS} time folds of every candidate: the spectrum rule\'s cut-off '
                    f'{chosen[0]:.3g} Hz and rest speed {chosen[1]:g} rad/s')
        others = ', '.join(f'{c:.3g} Hz / {r:g} rad/s {100 * e:.1f} %' for (c, r), e in self.scores.items()
                           if (c, r) != chosen)
        return (f'processing chosen by held-out error over {FOLDS} time folds of the training record at the '
                f'{self.band:.3g} Hz metric band: cut-off {chosen[0]:.3g} Hz, rest speed {chosen[1]:g} rad/s '
                f'({100 * self.scores[chosen]:.1f} % relative RMSE; {others})')


@dataclass
class ArmIdentification:
    """Everything one identification found (see as_json for the fields users read)."""

    arm: ArmModel
    base: BaseParameters
    estimate: Estimate
    train: Regression
    validation: Regression | None
    train_metrics: JointMetrics
    validation_metrics: JointMetrics | None
    n_samples: int
    validation_moving_metrics: JointMetrics | None = None
    warnings: list[str] = field(default_factory=list)
    options: ProcessingOptions = field(default_factory=ProcessingOptions)  # the processing the record had
    choice: ProcessingChoice | None = None  # how the cut-off and rest speed were chosen (identify_arm's choose)

    def with_estimator(self, estimator: str) -> ArmIdentification:
        """What identify_arm with `estimator` gives on the same record and options, from this identification's
        regressions (training and held out) without processing the record again; not 'iv', whose instruments
        need the record and the experiment's loop (identify_arm)."""
        if estimator == 'iv':
            raise InputError("estimator 'iv' needs the record and the experiment's loop: identify_arm")
        return _identified(self.arm, self.base, estimate(self.train, estimator, self.base.standard.values()),
                           self.train, self.validation, self.n_samples, self.options)

    @property
    def condition(self) -> float:
        """cond of the column-normalised base regressor (the acceptance policy's measure)."""
        return condition(self.train.w)

    @property
    def condition_unscaled(self) -> float:
        return condition(self.train.w, scaled=False)

    def log_det(self) -> float:
        """log det(W_b^T W_b / rows) of the column-normalised base regressor (D-optimality)."""
        scaled = self.train.w / np.where(np.linalg.norm(self.train.w, axis=0) > 0,
                                         np.linalg.norm(self.train.w, axis=0), 1.0)
        sign, value = np.linalg.slogdet(scaled.T @ scaled)
        return float(value) if sign > 0 else -math.inf

    def base_table(self) -> list[dict]:
        expressions = self.base.expressions()
        return [{'name': name, 'value': float(value), 'std': float(std), 'rel_std': float(rel),
                 'combines': expression}
                for name, value, std, rel, expression in zip(self.base.names, self.estimate.theta, self.estimate.std,
                                                             self.estimate.relative_std, expressions, strict=True)]

    def as_json(self) -> dict:
        return {
            'robot': self.arm.name, 'estimator': self.estimate.estimator, 'n_samples': self.n_samples,
            'n_base': self.base.count, 'n_standard': self.base.standard.p, 'cond': self.condition,
            'cond_unscaled': self.condition_unscaled, 'log_det': self.log_det(),
            'cutoff_hz': self.train.cutoff, 'lag_s': self.train.lag, 'velocity': self.train.velocity,
            'base_parameters': self.base_table(),
            'unidentifiable': list(self.base.unidentifiable()),
            'train': self.train_metrics.as_json(),
            'validation': self.validation_metrics.as_json() if self.validation_metrics else None,
            'validation_moving': (self.validation_moving_metrics.as_json() if self.validation_moving_metrics
                                  else None),
            'warnings': list(self.warnings),
            'metric_band_hz': self.validation.band if self.validation is not None else None,
            'processing_choice': None if self.choice is None else {
                'cutoff_hz': self.choice.options.cutoff_hz, 'rest_speed': self.choice.options.rest_speed,
                'folds': FOLDS, 'band_hz': self.choice.band,
                'candidates': [{'cutoff_hz': c, 'rest_speed': r, 'rel_rmse': e}
                               for (c, r), e in self.choice.scores.items()]},
        }

    def metrics_table(self) -> str:
        """The per-joint validation table (markdown)."""
        joints = self.train_metrics.joints
        lines = ['| run | band [Hz] | rate [Hz] | ' + ' | '.join(joints) + ' |', '|---|---|---|' + '---|' * len(joints)]
        for label, metrics in (('training', self.train_metrics), ('held out', self.validation_metrics),
                               ('held out, drives moving', self.validation_moving_metrics)):
            if metrics is None:
                continue
            cells = ' | '.join(f'{100 * r:.1f} % ({e:.3g} N m)' for r, e in
                               zip(metrics.rel_rmse, metrics.rmse, strict=True))
            lines.append(f'| {label} | {metrics.band_hz:.3g} | {metrics.rate_hz:.0f} | {cells} |')
        return '\n'.join(lines)

    def identified_arm(self) -> ArmModel:
        """The arm with the identified standard parameters (needs the consistent estimator's realisable set)."""
        if self.estimate.standard is None:
            raise InputError(f'{self.estimate.estimator} estimates base parameters only; the consistent estimator '
                             'gives a model that can be written')
        return self.base.standard.arm_with(self.estimate.standard)


def split(signals: ArmSignals, holdout: float) -> tuple[ArmSignals, ArmSignals]:
    """The first (1 - holdout) of the record for training, the rest held out."""
    if not 0.0 < holdout < 1.0:
        raise SignalError(f'holdout must be a fraction in (0, 1), got {holdout!r}')
    cut = int(round(len(signals) * (1.0 - holdout)))
    return signals.part(0, cut), signals.part(cut, len(signals))


def metric_band(options: ProcessingOptions, rate: float) -> float:
    """The band [Hz] held-out errors are reported in: options.metric_band_hz, at most METRIC_SHARE of the
    record's `rate`."""
    return min(options.metric_band_hz, METRIC_SHARE * rate)


def validation_options(train: Regression, options: ProcessingOptions, rate: float) -> ProcessingOptions:
    """How held-out data (a record at `rate` Hz) is processed: the training's lag and velocity route, every row
    kept (a model must predict the torque everywhere, resting or not), and the comparison at the fixed metric band
    B (metric_band), whatever the training's cut-off: q low-passed at 2B (the derivatives right to 0.4 % within B:
    4th-order zero-phase), then W and the torque (through the same filters, processing step 4) through the
    parallel filter at B. A lower training cut-off then no longer lowers the error by removing torque: the
    figures of two runs, settings or tools at one band compare."""
    band = metric_band(options, rate)
    return ProcessingOptions(cutoff_hz=2.0 * band, rate_hz=None, rest_speed=options.rest_speed, lag_s=train.lag,
                             order=options.order, parallel_ratio=0.5, drop_resting=False,
                             velocity=train.velocity if options.velocity == 'auto' else options.velocity,
                             metric_band_hz=options.metric_band_hz)


def choose_processing(base: BaseParameters, signals: ArmSignals, options: ProcessingOptions,
                      estimator: str = 'wls', progress: Callable[[str], None] | None = None) -> ProcessingChoice:
    """The q cut-off (CUTOFF_FACTORS x the spectrum rule, at most 0.4x the rate) and whether resting rows are
    dropped (options.rest_speed or 0: every row), chosen by the error each candidate's fit makes on held-out time
    folds of `signals` (FOLDS contiguous parts; each fit on the others, a break where the fold was taken out,
    evaluated as held-out data is, at the metric band: validation_options); the candidate with the least RMS of
    the relative RMSE over folds and joints. `estimator` 'wls' or 'ols' (the consistent fit is too slow to repeat:
    wls stands in for it). The rule alone ignores the noise and the model's errors; this judges by what
    identification is for, predicting torque it has not seen."""
    say = progress or (lambda message: None)
    rate = signals.rate
    longest = max((piece for _, piece in signals.pieces()), key=len)  # as regression decides its cut-off
    rule = motion_cutoff(longest.q, 1.0 / rate, CUTOFF_FACTOR, window=True)
    cutoffs = sorted({min(factor * rule, 0.4 * rate) for factor in CUTOFF_FACTORS})
    rests = sorted({options.rest_speed, 0.0}, reverse=True)
    edges = np.linspace(0, len(signals), FOLDS + 1).astype(int)
    fit_with = estimator if estimator in ('ols', 'wls') else 'wls'
    errors: dict[tuple[float, float], list[np.ndarray]] = {(c, r): [] for c in cutoffs for r in rests}
    for cutoff in cutoffs:
        say(f'judging the cut-off {cutoff:.3g} Hz on {FOLDS} time folds')
        trial = dataclasses.replace(options, cutoff_hz=cutoff, drop_resting=False)
        for k in range(FOLDS):
            try:
                train = regression(signals.without(edges[k], edges[k + 1]), base, trial)
                held = regression(signals.part(edges[k], edges[k + 1]), base,
                                  validation_options(train, options, rate))
            except SignalError:
                continue  # a fold too short for this cut-off's filters
            for rest in rests:
                rows = train if rest == 0.0 else train.select(~train.resting)
                try:
                    theta = estimate(rows, fit_with, base.standard.values()).theta
                except np.linalg.LinAlgError:
                    continue
                errors[(cutoff, rest)].append(np.array(joint_metrics(held, theta, signals.joint_names).rel_rmse))
    scores = {key: float(np.sqrt(np.nanmean(np.concatenate(values) ** 2))) if values else math.inf
              for key, values in errors.items()}
    cutoff, rest = min(scores, key=scores.get)
    if not math.isfinite(scores[(cutoff, rest)]):  # too short for folds: the rule, as given (the fit says more)
        return ProcessingChoice(dataclasses.replace(options, cutoff_hz=cutoffs[0]), {}, metric_band(options, rate))
    return ProcessingChoice(dataclasses.replace(options, cutoff_hz=cutoff, rest_speed=rest), scores,
                            metric_band(options, rate))


def identify_arm(arm: ArmModel, signals: ArmSignals, validation: ArmSignals | None = None,
                 estimator: str = 'wls', stribeck: bool = False, options: ProcessingOptions | None = None,
                 progress: Callable[[str], None] | None = None, coupling: str = 'free',
                 loop: ClosedLoop | None = None, choose: bool = False) -> ArmIdentification:
    """Identify the base parameters of `arm` from `signals`, validate on `validation` (held out). `coupling`:
    irb_model.regressor.StandardModel's ('free' gives a coupled wrist's paths their own friction and inertia;
    the same model as 'tied' for an arm without coupling). Estimator 'iv' needs the experiment's `loop` on the
    grid of `signals` (irb_ident.arm.iv). With `choose` and no cut-off in `options`, the cut-off and the rest
    speed are chosen by choose_processing (said in the warnings and in as_json's 'processing_choice')."""
    say = progress or (lambda message: None)
    options = options or ProcessingOptions()
    standard = StandardModel(arm, stribeck=stribeck, coupling=coupling)
    say(f'base parameters of {arm.name or "the arm"} (QR of {standard.p} standard columns)')
    base = BaseParameters.of(standard)
    choice = None
    if choose and options.cutoff_hz is None:
        choice = choose_processing(base, signals, options, estimator, say)
        options = choice.options
    say(f'{base.count} base parameters; filtering, differentiating and building the regressor of '
        f'{len(signals)} samples')
    train = regression(signals, base, options)
    if len(train.y) < base.count:  # fewer equations than unknowns: no estimator can separate the parameters
        raise _too_short(arm, signals, base, train, _rank(train))
    say(f'torque lag {1e3 * train.lag:.2f} ms; {len(train.y)} rows at {train.rate:.0f} Hz; estimating ({estimator})')
    if estimator == 'iv':
        if loop is None:
            raise InputError("estimator 'iv' needs the experiment's closed loop (controller and reference)")
        say('simulating the identified twin under the experiment\'s loop for the instruments')
        result = instrumental(train, signals, loop, options)
    else:
        result = estimate(train, estimator, standard.values())
    held_out = None
    if validation is not None:
        say('validating on the held-out part')
        held_out = regression(validation, base, validation_options(train, options, validation.rate))
    outcome = _with_notes(_identified(arm, base, result, train, held_out, len(signals), options), signals, validation)
    if choice is not None:
        outcome.choice = choice
        outcome.warnings.insert(0, choice.note())
    return outcome


def _identified(arm: ArmModel, base: BaseParameters, result: Estimate, train: Regression, held_out: Regression | None,
                samples: int, options: ProcessingOptions) -> ArmIdentification:
    """The identification of `result` on `train`: metrics on the training and held-out rows, and warnings."""
    joints = tuple(arm.joint_names)
    outcome = ArmIdentification(arm, base, result, train, held_out, joint_metrics(train, result.theta, joints),
                                joint_metrics(held_out, result.theta, joints) if held_out else None, samples,
                                joint_metrics(held_out.select(~held_out.resting), result.theta, joints)
                                if held_out else None, options=options)
    outcome.warnings.extend(_warnings(outcome, options))
    return outcome


def _with_notes(outcome: ArmIdentification, *records: ArmSignals | None) -> ArmIdentification:
    """The notes of the records (resampling, dead channels) first among the warnings."""
    notes = [note for record in records if record is not None for note in record.notes]
    outcome.warnings[:0] = list(dict.fromkeys(notes))
    return outcome


def _warnings(outcome: ArmIdentification, options: ProcessingOptions) -> list[str]:
    found = []
    cond = outcome.condition
    if not cond <= CONDITION_BAD:
        found.append(f'cond {cond:.3g} of the normalised base regressor > {CONDITION_BAD:g}: NOT persistently '
                     'exciting; some base parameters are noise (design an excitation: irb-excite --design)')
    poor = [name for name, rel in zip(outcome.base.names, outcome.estimate.relative_std, strict=True)
            if not rel <= POORLY_IDENTIFIED]
    if poor:
        shown = ', '.join(poor[:8]) + (', ...' if len(poor) > 8 else '')
        found.append(f'{len(poor)} of {outcome.base.count} base parameters poorly identified (relative standard '
                     f'deviation > {100 * POORLY_IDENTIFIED:.0f} %): {shown}')
    problems = realisation_problems(outcome.base, outcome.estimate, outcome.base.standard.values())
    if problems:
        found.append(f'{outcome.estimate.estimator} estimate not physically realisable with the model\'s other '
                     f'parameters ({problems[0]}{"; ..." if len(problems) > 1 else ""}): use --estimator '
                     'consistent for a model to load')
    share = outcome.train.dropped_resting / max(outcome.train.dropped_resting + len(outcome.train.y), 1)
    if share > 0.2:
        found.append(f'{100 * share:.0f} % of the rows dropped: drives slower than {options.rest_speed:g} rad/s')
    found.extend(_scale_warnings(outcome))
    return found


def _scale_warnings(outcome: ArmIdentification) -> list[str]:
    """A joint whose measured torque is far from what the nominal model predicts along the same motion (the
    least-squares gain outside 1/SCALE_NOTE .. SCALE_NOTE, where the model predicts at least MODEL_SHARE of the
    effort limit): a log in another unit, motor-side torque, or a gear ratio the description lacks."""
    train, standard = outcome.train, outcome.base.standard
    nominal = train.w @ outcome.base.values(standard.values())
    limits = np.asarray(outcome.arm.limits['effort'], float)
    far = []
    for j, name in enumerate(outcome.arm.joint_names):
        rows = train.joint == j
        if not np.any(rows) or np.sqrt(np.mean(nominal[rows] ** 2)) < MODEL_SHARE * limits[j]:
            continue
        gain = float(scales(nominal[rows], train.y[rows]))
        if not 1.0 / SCALE_NOTE <= gain <= SCALE_NOTE:
            far.append(f'{name} {gain:.3g}x')
    if not far:
        return []
    return [f'measured torque against the nominal model\'s along the same motion: {", ".join(far)} (outside '
            f'{1 / SCALE_NOTE:.2g} .. {SCALE_NOTE:g}): check the log\'s unit and side (motor or joint), the gear '
            'ratios and the payload']


def too_short(arm: ArmModel, signals: ArmSignals, options: ProcessingOptions | None, stribeck: bool,
              coupling: str, error: Exception) -> InputError:
    """The cause of a fit that failed on a rank-deficient regression (np.linalg's 'Matrix is not positive
    definite' in the consistent fit from a wild least-squares start): the rows and rank that the filters' edges
    and decimation leave of the record against the base parameters, which need rank = their number."""
    base = BaseParameters.of(StandardModel(arm, stribeck=stribeck, coupling=coupling))
    train = regression(signals, base, options or ProcessingOptions())
    rank = _rank(train)
    if rank >= base.count:
        return InputError(f'the fit failed ({error}) on {len(signals)} samples ({len(signals) / signals.rate:.3g} s '
                          f'at {signals.rate:.6g} Hz, {len(train.y)} regression rows of rank {rank})')
    return _too_short(arm, signals, base, train, rank)


def _rank(train: Regression) -> int:
    return int(np.linalg.matrix_rank(train.w)) if len(train.y) else 0


def _too_short(arm: ArmModel, signals: ArmSignals, base: BaseParameters, train: Regression, rank: int) -> InputError:
    """A regression of lower rank than the base parameters: what the record left, and what is needed."""
    duration = len(signals) / signals.rate
    return InputError(f'the record is too short to identify {arm.name or "the arm"}: {len(signals)} samples '
                      f'({duration:.3g} s at {signals.rate:.6g} Hz) leave {len(train.y)} regression rows after the '
                      f'filters\' edges, decimation to {train.rate:.4g} Hz and the resting rows, of rank {rank}; '
                      f'the {base.count} base parameters need rank {base.count} (at least {base.count} rows of '
                      'moving joints; in practice several periods of a designed excitation: irb-excite --design)')


def same_arm(a: ArmModel, b: ArmModel) -> bool:
    """The same joints and kinematics (joint placements within 1e-9): models of one robot."""
    return (tuple(a.joint_names) == tuple(b.joint_names)
            and len(a.model.jointPlacements) == len(b.model.jointPlacements)
            and all(np.allclose(x.homogeneous, y.homogeneous, atol=1e-9)
                    for x, y in zip(a.model.jointPlacements, b.model.jointPlacements, strict=True)))


def change_evidence(result: ArmIdentification, theta: np.ndarray, previous: ArmModel) -> tuple[Evidence, np.ndarray]:
    """What irb_ident.acceptance.assess needs to judge the base parameters `theta` against the model `previous`
    (check 4 per joint, on the training regression: each row's joint, the floor MODEL_SHARE of the previous
    model's effort limits), and the previous model's base parameters. InputError when `previous` is not a model
    of the identified arm (other joints or kinematics)."""
    if not same_arm(result.arm, previous):
        raise InputError(f'the previous model is not a model of {result.arm.name or "the identified arm"} (other '
                         'joints or kinematics)')
    before = result.base.values(result.base.standard.values(previous))
    evidence = Evidence(result.base.names, np.asarray(theta, float), result.train.w, result.train.y,
                        groups=result.train.joint, group_names=tuple(result.arm.joint_names),
                        group_floor=MODEL_SHARE * np.asarray(previous.limits['effort'], float))
    return evidence, before
