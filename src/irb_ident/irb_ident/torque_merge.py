"""The controller's motor-torque log merged into a joint log (ROS-free): the real-robot identification workflow.

An ABB controller streams joint positions over EGM but no torque; a RAPID background task logs the motor torque
test signals (config/rapid/TorqueLog.mod; irb-fake-egm writes the same file) as CSV rows `time, joint, torque`
on the controller's clock. The joint log (a bag recorded from egm_driver_node's /joint_states) runs on the PC's
clock. The two clocks differ by an unknown offset, found here by cross-correlation:

- the torque the robot's model predicts along the joint log, tau_m(t) = ID(q, q', q'') with q' and q'' from
  the positions by a zero-phase filter (Butterworth forwards and backwards) and central differences: the
  driver's own velocity estimate lags (a 20 Hz low-pass lags 8 ms, two samples at 250 Hz), and a lag in tau_m
  would become an error of the offset; and the logged torque, both per joint normalised (zero mean, unit deviation) and
  resampled on the torque log's own uniform grid;
- the lag maximising the sum over joints of their correlation (scipy.signal.correlate), refined to a fraction of
  a sample by a parabola through the peak and its neighbours.

The model need not be right (it is what identification will correct): a nominal model's torque has the shape of
the true one (gravity and inertia move with the path), which is all the correlation needs. The merged bag holds
/joint_states of the overlap of the two logs, efforts interpolated from the torque log at the joint log's stamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from irb_ident.bag_import import CsvError, csv_rows
from irb_ident.bags import BagError, read_arm_run, write_arm_bag


@dataclass(frozen=True)
class TorqueLog:
    """Times [s] (M, uniform-ish, the controller's clock) and torques [N m] (M x n) of `joints`."""

    t: np.ndarray
    torque: np.ndarray
    joints: tuple[str, ...]


def read_torque_log(path: str | Path, joints: tuple[str, ...]) -> TorqueLog:
    """The long CSV `time, joint, torque` of `joints` (CsvError, one line, for a missing file or column, a bad
    cell, a joint missing at some time, or fewer than 2 times)."""
    path = Path(path)
    rows = csv_rows(path)
    header = [cell.strip().lower() for cell in rows[0]] if rows else []
    if header[:3] != ['time', 'joint', 'torque']:
        raise CsvError(f'{path}: expected the columns time, joint, torque, got {", ".join(header) or "nothing"}')
    values: dict[float, dict[str, float]] = {}
    for k, row in enumerate(rows[1:], start=1):
        if not any(cell.strip() for cell in row):
            continue
        try:
            t, joint, torque = float(row[0]), row[1].strip(), float(row[2])
        except (ValueError, IndexError):
            raise CsvError(f'{path}: line {k + 1} is not time, joint, torque: {",".join(row)}') from None
        if not (np.isfinite(t) and np.isfinite(torque)):
            raise CsvError(f'{path}: line {k + 1} has a non-finite value')
        values.setdefault(t, {})[joint] = torque
    times = sorted(values)
    incomplete = next((t for t in times if any(j not in values[t] for j in joints)), None)
    if incomplete is not None:
        missing = [j for j in joints if j not in values[incomplete]]
        raise CsvError(f'{path}: no torque of {", ".join(missing)} at time {incomplete:g} s')
    if len(times) < 2:
        raise CsvError(f'{path}: {len(times)} time(s), a log needs at least 2')
    return TorqueLog(np.array(times), np.array([[values[t][j] for j in joints] for t in times]), joints)


@dataclass(frozen=True)
class Alignment:
    """t_joint = t_torque + offset [s]; the correlation (mean over joints, in [-1, 1]) at the chosen lag."""

    offset: float
    correlation: float


def _normalised(x: np.ndarray) -> np.ndarray:
    spread = x.std(axis=0)
    return (x - x.mean(axis=0)) / np.where(spread > 0, spread, 1.0)


def align(t: np.ndarray, q: np.ndarray, arm: Any, log: TorqueLog, cutoff: float = 10.0) -> Alignment:
    """The clock offset between the joint log (t, q) and the torque log, by the module docstring's method."""
    from scipy.signal import butter, correlate, sosfiltfilt

    step = float(np.median(np.diff(log.t)))
    grid = np.arange(t[0], t[-1], step)
    if len(grid) < 16 or len(log.t) < 16:
        raise BagError('the logs are too short to align (fewer than 16 samples of the torque log\'s step)')
    positions = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    sos = butter(2, min(cutoff, 0.4 / step), fs=1.0 / step, output='sos')
    smooth = sosfiltfilt(sos, positions, axis=0)
    velocity = np.gradient(smooth, step, axis=0)
    acceleration = np.gradient(velocity, step, axis=0)
    predicted = np.array([arm.inverse_dynamics(a, b, c) for a, b, c in zip(positions, velocity, acceleration,
                                                                                strict=True)])
    logged = np.column_stack([np.interp(np.arange(log.t[0], log.t[-1], step), log.t, log.torque[:, j])
                              for j in range(log.torque.shape[1])])
    a, b = _normalised(predicted), _normalised(logged)
    score = sum(correlate(a[:, j], b[:, j], mode='full', method='fft') for j in range(a.shape[1]))
    peak = int(np.argmax(score))
    lag = peak - (len(b) - 1)  # a[k + lag] ~ b[k]
    refine = 0.0
    if 0 < peak < len(score) - 1:
        left, middle, right = score[peak - 1], score[peak], score[peak + 1]
        curvature = left - 2 * middle + right
        refine = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    overlap = len(a) - abs(lag) if abs(lag) < len(a) else 1
    correlation = float(score[peak] / (a.shape[1] * max(overlap, 1)))
    # a starts at t[0] on the PC's clock, b at log.t[0] on the controller's: a[k + lag] ~ b[k] means
    # t[0] + (k + lag) step = log.t[0] + k step + offset
    return Alignment(float(t[0] + (lag + refine) * step - log.t[0]), correlation)


@dataclass(frozen=True)
class MergeReport:
    out: Path
    offset: float
    correlation: float
    samples: int
    dropped: int  # joint samples outside the torque log


def merge_torque(bag: str | Path, torque_csv: str | Path, out: str | Path, arm: Any,
                 min_correlation: float = 0.5) -> MergeReport:
    """Write `out`: the bag's /joint_states with efforts from the torque log, aligned (module docstring). BagError
    when the alignment is doubtful (mean correlation below `min_correlation`: the wrong log, or no motion)."""
    run = read_arm_run(bag, require_effort=False)
    if run.qd is None:
        raise BagError(f'{bag}: /joint_states has no velocities (irb-identify needs them)')
    log = read_torque_log(torque_csv, run.joints)
    found = align(run.t, run.q, arm, log)
    if found.correlation < min_correlation:
        raise BagError(f'{torque_csv} does not match {bag}: best correlation {found.correlation:.2f} (below '
                       f'{min_correlation:g}); is it the log of this run?')
    shifted = log.t + found.offset
    inside = (run.t >= shifted[0]) & (run.t <= shifted[-1])
    if np.count_nonzero(inside) < 2:
        raise BagError(f'{bag} and {torque_csv} do not overlap in time')
    effort = np.column_stack([np.interp(run.t[inside], shifted, log.torque[:, j]) for j in range(len(run.joints))])
    write_arm_bag(out, run.t[inside], run.q[inside], run.qd[inside], effort, run.joints)
    return MergeReport(Path(out), found.offset, found.correlation, int(np.count_nonzero(inside)),
                       int(np.count_nonzero(~inside)))
