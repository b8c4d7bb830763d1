"""The estimate-acceptance policy: when an identified model may be written to a file or pushed into a controller.

One policy, written against the linear-in-parameters regression y = Phi theta that every estimator of the suite
solves (the joint-6 SVF regression of eq. 3.12-3.18 and the whole-arm base-parameter regression), applied by
irb_ident.pipeline for `irb-identify --out` and `ident_node`'s push alike. An estimate is accepted only when all
four checks pass; each refusal says why in one line:

1. **Persistent excitation**: cond(Phi column-normalised) <= `max_condition`. Beyond it some parameter
   combination is barely seen by the data (a resting joint gives cond = inf) and its estimate is noise.
2. **Physical consistency**: the model's own sign conditions (Joint6Params.physical_problems: k1 >= 0, k2 >= 0,
   ku > 0, and the gravity terms within what the inertia allows; for the arm: positive-definite pseudo-inertia).
3. **Split-half agreement**: the estimates from the first and the second half of the record, both applied to
   the whole record, predict y within `max_split_half` of ||y|| of each other:
   ||Phi (theta_a - theta_b)|| / ||y||. A varying or unmodelled effect makes the halves disagree.
4. **Plausibility against the previous model** (when one is known: the controller's current parameters or a
   file): no parameter changes by more than `max_change` relative to its previous value,
   |theta_i - prev_i| / max(|prev_i|, s_i), where s_i = 0.01 ||y|| / ||Phi_i|| is the value at which parameter
   i would explain 1 % of the record (so a parameter the data hardly sees, k4 = 0.0032 on joint 6, is not
   judged by the noise in its last digits). A real change of the plant (a new payload) exceeds it too: then
   the user raises `max_change` or forces.
   For the whole arm (evidence with `groups`: each row's joint) check 4 is judged per joint on what the models
   predict along the record, not per base parameter (58 of them, many barely seen): the least-squares scale
   g_j = <Phi_j theta, Phi_j prev> / ||Phi_j prev||^2 of the estimate's torque on the previous model's must lie
   within 1/`max_scale` .. `max_scale` on every joint where the previous model predicts at least MODEL_SHARE of
   the joint's effort limit (RMS; the caller gives the floor in N m); a joint below it is not judged (a URDF
   without friction predicts next to nothing on a wrist: there is no scale to compare). A torque log in another
   unit (x 0.01, x 1000) or side (the gear ratio, 30-150) scales every prediction by 10 or more; what a model
   error does is measured (irb_bags.torque_merge: up to 2.6, the IRB 140's wrist with an unknown 5 kg load;
   the real TX40 identified against its frictionless URDF 1.75, 1.12, 1.02 on joints 1-3), so MAX_SCALE = 4 keeps
   1.5x above the one and 2.5x below the other. A relative change in the torque would refuse every first
   identification of a real arm against its catalogue model (the TX40: 69-99 % on every joint).

Check 3 is measured in what the model predicts, because the halves of a record see the same kind of motion and
must predict it alike; check 4 is measured parameter by parameter, because a poorly exciting record (the
thesis's pi/4 sine: k2, k3, ku 50-75 % off under noise) can predict its own data within 12 % with a model whose
inertia is four times too small. Forcing (`--force`, `force_apply`) writes or applies a refused estimate anyway.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from irb_model.errors import InputError
from irb_model.torque_scale import MAX_SCALE, scales

CONDITION_BAD = 200.0  # cond of the column-normalised regressor beyond which the data is not persistently exciting


@dataclass(frozen=True)
class AcceptancePolicy:
    """Thresholds of the four checks (dimensionless); the defaults are the documented policy."""

    max_condition: float = CONDITION_BAD
    max_split_half: float = 0.10
    max_change: float = 0.5
    max_scale: float = MAX_SCALE

    def __post_init__(self) -> None:
        for name in ('max_condition', 'max_split_half', 'max_change', 'max_scale'):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f'acceptance {name} must be a finite number > 0, got {value!r}')
        if self.max_scale < 1:
            raise InputError(f'acceptance max_scale must be >= 1, got {self.max_scale!r}')


@dataclass(frozen=True)
class Evidence:
    """What an estimator found, in the form every linear-in-parameters model gives it."""

    names: tuple[str, ...]
    theta: np.ndarray           # the estimate to be judged
    phi: np.ndarray             # regression matrix (samples x parameters)
    y: np.ndarray               # regressand
    physical_problems: tuple[str, ...] = ()
    groups: np.ndarray | None = None   # per row, its joint (0 .. len(group_names) - 1): check 4 per joint's scale
    group_names: tuple[str, ...] = ()
    group_floor: np.ndarray | None = None  # per joint, the previous model's RMS prediction [N m] to judge it


@dataclass(frozen=True)
class Verdict:
    """accepted, the reasons for a refusal (empty when accepted) and every check's figure."""

    accepted: bool
    reasons: tuple[str, ...]
    figures: dict[str, float] = field(default_factory=dict)

    def summary(self) -> str:
        figures = ', '.join(f'{k} {v:.3g}' for k, v in self.figures.items())
        if self.accepted:
            return f'accepted ({figures})'
        return 'refused: ' + '; '.join(self.reasons)


def normalised_condition(phi: np.ndarray) -> float:
    """cond of Phi with every column scaled to unit norm (a column of zeros: inf)."""
    norms = np.linalg.norm(phi, axis=0)
    if phi.size == 0 or np.any(norms == 0) or not np.all(np.isfinite(phi)):
        return math.inf
    with np.errstate(divide='ignore'):
        return float(np.linalg.cond(phi / norms))


def prediction_difference(phi: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """||Phi (a - b)|| / ||y||: how differently two parameter vectors predict the record (inf if y = 0)."""
    scale = float(np.linalg.norm(y))
    difference = float(np.linalg.norm(phi @ (np.asarray(a, float) - np.asarray(b, float))))
    if scale == 0.0 or not math.isfinite(scale):
        return math.inf if difference > 0 or scale == 0.0 else math.nan
    return difference / scale


def relative_changes(phi: np.ndarray, y: np.ndarray, theta: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """|theta_i - prev_i| / max(|prev_i|, s_i) with s_i = 0.01 ||y|| / ||Phi_i|| (check 4)."""
    norms = np.linalg.norm(phi, axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        significance = np.where(norms > 0, 0.01 * float(np.linalg.norm(y)) / norms, np.inf)
        scale = np.maximum(np.abs(previous), significance)
        changes = np.abs(theta - previous) / scale
    return np.where(np.isfinite(scale) & (scale > 0), changes, np.where(theta == previous, 0.0, np.inf))


def group_scales(evidence: Evidence, theta: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Per group (joint) of `evidence`: the scale of Phi_g theta on Phi_g previous (check 4 for the arm); NaN
    where the previous prediction's RMS is below the group's floor (not judged)."""
    phi, groups = np.asarray(evidence.phi, float), np.asarray(evidence.groups)
    count = len(evidence.group_names)
    floor = np.zeros(count) if evidence.group_floor is None else np.asarray(evidence.group_floor, float)
    found = np.full(count, np.nan)
    for g in range(count):
        rows = groups == g
        if not np.any(rows):
            continue
        before, after = phi[rows] @ previous, phi[rows] @ theta
        if math.sqrt(float(np.mean(before**2))) >= floor[g]:
            found[g] = float(scales(before, after))
    return found


def split_half_difference(phi: np.ndarray, y: np.ndarray) -> float:
    """The halves' least-squares estimates compared on the whole record (check 3)."""
    half = len(y) // 2
    if half < phi.shape[1]:
        return math.inf
    halves = [np.linalg.lstsq(phi[part], y[part], rcond=None)[0] for part in (slice(0, half), slice(half, None))]
    return prediction_difference(phi, y, halves[0], halves[1])


def _fmt(value: float) -> str:
    return 'inf' if value == math.inf else f'{value:.3g}'


def assess(evidence: Evidence, previous: Sequence[float] | None = None,
           policy: AcceptancePolicy | None = None) -> Verdict:
    """Apply the four checks to `evidence`; `previous` is the model the estimate would replace (same order)."""
    policy = policy or AcceptancePolicy()
    phi, y, theta = np.asarray(evidence.phi, float), np.asarray(evidence.y, float), np.asarray(evidence.theta, float)
    if phi.ndim != 2 or phi.shape != (len(y), len(evidence.names)) or theta.shape != (len(evidence.names),):
        raise InputError(f'evidence shapes disagree: Phi {phi.shape}, y {y.shape}, theta {theta.shape} for '
                         f'{len(evidence.names)} parameters')
    reasons: list[str] = []
    figures: dict[str, float] = {}
    if not np.all(np.isfinite(theta)):
        reasons.append('the estimate is not finite')
    condition = normalised_condition(phi)
    figures['cond'] = condition
    if not condition <= policy.max_condition:
        reasons.append(f'not persistently exciting: regressor condition {_fmt(condition)} > '
                       f'{policy.max_condition:g} (a resting or single-sine record cannot separate the parameters)')
    reasons += [f'unphysical: {problem}' for problem in evidence.physical_problems]
    split = split_half_difference(phi, y)
    figures['split_half'] = split
    if not split <= policy.max_split_half:
        reasons.append(f'the two halves of the record disagree: their estimates predict it {_fmt(split)} of ||y|| '
                       f'apart (> {policy.max_split_half:g}): a varying or unmodelled effect')
    if previous is not None:
        previous = np.asarray(previous, float)
        if previous.shape != theta.shape or not np.all(np.isfinite(previous)):
            raise InputError(f'previous model must be {len(theta)} finite values, got {previous.tolist()}')
        if evidence.groups is not None:
            reasons += _scale_reasons(evidence, theta, previous, policy, figures)
            return Verdict(not reasons, tuple(reasons), figures)
        changes = relative_changes(phi, y, theta, previous)
        worst = int(np.argmax(changes))
        figures['change'] = float(changes[worst])
        if not changes[worst] <= policy.max_change:
            moved = [f'{name} {prev:.4g} -> {new:.4g}' for name, prev, new, change
                     in zip(evidence.names, previous, theta, changes, strict=True) if change > policy.max_change]
            reasons.append(f'implausible against the previous model: {", ".join(moved)} (changes above '
                           f'{policy.max_change:.0%}); if the robot really changed (a new payload), raise '
                           'max_change or force')
    return Verdict(not reasons, tuple(reasons), figures)


def _scale_reasons(evidence: Evidence, theta: np.ndarray, previous: np.ndarray, policy: AcceptancePolicy,
                   figures: dict[str, float]) -> list[str]:
    """Check 4 for grouped evidence (the arm): every judged joint's scale within 1/max_scale .. max_scale."""
    found = group_scales(evidence, theta, previous)
    judged = np.isfinite(found)
    if not judged.any():
        return ['the previous model predicts next to no torque on any joint (below the floor): nothing to judge '
                'the estimate against; force if that model is meant to be replaced']
    with np.errstate(divide='ignore'):
        factors = np.where(found[judged] > 0, np.maximum(found[judged], 1.0 / found[judged]), np.inf)
    figures['scale'] = float(np.max(factors))
    outside = [f'{name} x {value:.3g}' for name, value, ok in zip(evidence.group_names, found, judged, strict=True)
               if ok and not 1.0 / policy.max_scale <= value <= policy.max_scale]
    if not outside:
        return []
    return [f'implausible against the previous model: the predicted torque of {", ".join(outside)} along the record '
            f'(outside 1/{policy.max_scale:g} .. {policy.max_scale:g}: a torque log in another unit or side?); if the '
            'robot really changed, raise max_scale or force']
