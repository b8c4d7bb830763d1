"""Runs read from a bag's /joint_states: `read_arm_run` (n joints at once) and `read_joint_run` (one joint).

The first message's shape is decoded in bulk through its byte template (irb_bags.layout), messages of another
shape one by one. Messages that repeat the previous stamp (sim_node's lockstep hand-shake) are dropped; stamps
that go backwards split the stream into runs, of which one is read (the longest by default, with a warning);
gaps in its stamps are reported (irb_bags.stamps). Every failure is a one-line BagError.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np

from irb_bags.cdr import JOINT_STATES, NS, TOPICS, TYPESTORE
from irb_bags.directory import bag_directory, bag_errors, read_topic
from irb_bags.errors import BagError
from irb_bags.layout import joint_state_layout
from irb_bags.stamps import Gap, RunSpan, describe_gaps, describe_runs, distinct, run_spans, stamp_gaps

_LOG = logging.getLogger(__name__)  # read_arm_run's warnings (a bag with several runs, gaps)


@dataclass(frozen=True, eq=False, kw_only=True)
class _StampedRun:
    """What JointRun and ArmRun say about the run read, besides the samples: the messages dropped because they
    repeated the previous stamp (lockstep hand-shake), the index of the run read among all `runs` of the bag,
    the `gaps` in its stamps (lost messages) and `warnings` saying both in words (also logged)."""

    repeated_stamps: int = 0
    run: int = 0
    runs: tuple[RunSpan, ...] = ()
    gaps: tuple[Gap, ...] = ()
    warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.t)  # every subclass has t


@dataclass(frozen=True, eq=False)
class JointRun(_StampedRun):
    """One joint's samples from /joint_states: t [s] (header stamps), q [rad], qd [rad/s], u [N m] (effort,
    the applied torque), the sampling rate [Hz] estimated from the stamps, and where they came from.

    A bag can hold several runs (the stamps go back, e.g. to 0 when sim_node restarts): `runs` lists them all,
    `run` is the index of the one read. `gaps` are those in its stamps (lost messages); `warnings` says both
    in words (read_joint_run also logs them)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    rate: float
    joint: str
    source: Path


@dataclass(frozen=True, eq=False)
class ArmRun(_StampedRun):
    """n joints' samples from /joint_states, all at once: t [s] (N, header stamps), q [rad], qd [rad/s] (None
    when the bag has no velocities and read_arm_run was told not to require them) and effort [N m] as (N, n)
    arrays with a column per joint of `joints`, the rate [Hz] from the median step, and where they came from;
    `repeated_stamps`, `run`, `runs`, `gaps` and `warnings` as in JointRun."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    effort: np.ndarray | None  # None: the bag has no efforts and read_arm_run was told not to require them
    joints: tuple[str, ...]
    rate: float
    source: Path

    def joint_run(self, joint: str) -> JointRun:
        """One joint of the run as a JointRun (u = its effort)."""
        if joint not in self.joints:
            raise BagError(f'{self.source}: joint {joint} was not read (joints: {", ".join(self.joints)})')
        if self.qd is None:
            raise BagError(f'{self.source}: {JOINT_STATES} has no velocity for {joint}')
        k = self.joints.index(joint)
        return JointRun(self.t, self.q[:, k], self.qd[:, k], self.effort[:, k], self.rate, joint, self.source,
                        **{f.name: getattr(self, f.name) for f in dataclass_fields(_StampedRun)})


_STATE_FIELDS = ('position', 'velocity', 'effort')


def _joint_columns(names: Sequence[str], joints: Sequence[str] | None, source: Path) -> tuple[str, ...]:
    """The joints to read (default all of `names`, the first message's), each once and each in `names`."""
    wanted = tuple(names) if joints is None else tuple(joints)
    if not wanted:
        raise BagError(f'{source}: no joints to read')
    if len(set(wanted)) != len(wanted):
        raise BagError(f'{source}: joints {", ".join(wanted)} name one twice')
    absent = [joint for joint in wanted if joint not in names]
    if absent:
        raise BagError(f'{source}: joint{"s" * (len(absent) > 1)} {", ".join(absent)} '
                       f'{"are" if len(absent) > 1 else "is"} not in {JOINT_STATES} (joints: '
                       f'{", ".join(names) or "none"})')
    return wanted


def _decode_joints(raws: list[bytes], joints: Sequence[str] | None, source: Path,
                   require_velocity: bool, require_effort: bool = True
                   ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray]:
    """The joints read, the fields read (position, velocity unless absent and not required, effort), the stamps
    [ns] (N) and the values (N x fields x joints) of JointState CDR messages.

    The shape of the first message is decoded in bulk with its byte template; messages of another shape
    (other names, order or lengths) are deserialized one by one and matched by name.
    """
    msgtype = TOPICS[JOINT_STATES]
    first = TYPESTORE.deserialize_cdr(raws[0], msgtype)
    names = tuple(first.name)
    wanted = _joint_columns(names, joints, source)
    sizes = (len(first.position), len(first.velocity), len(first.effort))
    fields = tuple(name for name, size, required in zip(_STATE_FIELDS, sizes, (True, require_velocity, require_effort),
                                                         strict=True) if required or size)
    index = [names.index(joint) for joint in wanted]
    for name in fields:
        lacking = [joint for joint, i in zip(wanted, index, strict=True) if i >= sizes[_STATE_FIELDS.index(name)]]
        if lacking:
            raise BagError(f'{source}: {JOINT_STATES} has no {name} for {", ".join(lacking)}'
                           + (' (require_velocity=False reads a bag without velocities)' if name == 'velocity'
                              and not sizes[1] else ''))
    layout = joint_state_layout(names, sizes, first.header.frame_id)
    starts = dict(zip(_STATE_FIELDS, np.cumsum([0, *sizes[:2]]).tolist(), strict=True))
    columns = np.array([[starts[name] + i for i in index] for name in fields])
    n = len(raws)
    stamps, values = np.zeros(n, np.int64), np.zeros((n, len(fields), len(wanted)))
    same_size = np.fromiter(map(len, raws), np.int64, n) == layout.size
    fast = np.flatnonzero(same_size)
    joined = b''.join(raws) if len(fast) == n else b''.join(raws[k] for k in fast)
    rows = np.frombuffer(joined, np.uint8).reshape(len(fast), layout.size)
    matches, fast_stamps, fast_values = layout.unpack(rows)
    stamps[fast[matches]], values[fast[matches]] = fast_stamps[matches], fast_values[matches][:, columns]
    done = np.zeros(n, bool)
    done[fast[matches]] = True
    for k in np.flatnonzero(~done):
        msg = TYPESTORE.deserialize_cdr(raws[k], msgtype)
        try:
            order = [list(msg.name).index(joint) for joint in wanted]
            values[k] = [getattr(msg, name)[order] for name in fields]
        except (ValueError, IndexError):
            raise BagError(f'{source}: {JOINT_STATES} message {k} has no {", ".join(fields)} for all of '
                           f'{", ".join(wanted)}') from None
        stamps[k] = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
    return wanted, fields, stamps, values


def read_arm_run(path: str | Path, joints: Sequence[str] | None = None, run: int | None = None,
                 require_velocity: bool = True, require_effort: bool = True) -> ArmRun:
    """Read the samples of `joints` (default every joint of the first message, in its order) from a bag's
    /joint_states, all at once: t (N), q, qd, effort (N x n).

    Messages that repeat the previous stamp are dropped, and `run` picks a run, as in read_joint_run. BagError
    (one line) for a joint not in /joint_states, a field (position, velocity, effort) without a value for every
    joint read, a non-finite value in the run read (the first one is named: sample, stamp, field, joint) and a
    run of fewer than 2 samples. A bag written without velocities (an empty velocity field: write_arm_bag with
    qd None) reads with `require_velocity=False`, giving qd None; one without efforts (a position-controlled
    robot's driver: egm_driver_node) with `require_effort=False`, giving effort None.
    """
    directory = bag_directory(path)
    raws = read_topic(directory, JOINT_STATES)
    if len(raws) < 2:
        raise BagError(f'{directory}: {len(raws)} messages on {JOINT_STATES}, a run needs at least 2')
    with bag_errors(directory):
        wanted, fields, stamps, values = _decode_joints(raws, joints, directory, require_velocity, require_effort)
    keep = distinct(stamps)
    stamps, values = stamps[keep], values[keep]
    runs = run_spans(stamps)
    warnings = []
    if run is not None and not 0 <= run < len(runs):
        raise BagError(f'{directory}: no run {run}: {JOINT_STATES} holds {len(runs)} run(s): {describe_runs(runs)}')
    if len(runs) > 1:
        automatic = run is None
        if run is None:
            run = max(range(len(runs)), key=lambda k: (runs[k].stop - runs[k].start, k))
        warnings.append(f'{directory}: {JOINT_STATES} holds {len(runs)} runs (the stamps go back: a restarted '
                        f'simulator?): {describe_runs(runs)}; reading run {run}'
                        + (', the longest (run=K reads another)' if automatic else ''))
    chosen = runs[run or 0]
    stamps, values = stamps[chosen.start:chosen.stop], values[chosen.start:chosen.stop]
    if len(stamps) < 2:
        raise BagError(f'{directory}: run {run or 0} of {JOINT_STATES} has {len(stamps)} distinct stamp(s), a run '
                       f'needs at least 2' + (f' ({describe_runs(runs)})' if len(runs) > 1 else ''))
    where = f'{directory}: {JOINT_STATES}' + (f' run {run}' if len(runs) > 1 else '')
    bad = ~np.isfinite(values)
    if bad.any():
        sample, field, joint = (int(i[0]) for i in np.nonzero(bad))
        raise BagError(f'{where} sample {sample} (t = {stamps[sample] / NS:.6f} s) has a non-finite '
                       f'{fields[field]} of {wanted[joint]} ({int(bad.any(axis=(1, 2)).sum())} such samples)')
    gaps = stamp_gaps(stamps)
    if gaps:
        warnings.append(f'{where}: {describe_gaps(gaps)}')
    for warning in warnings:
        _LOG.warning(warning)
    arrays = [stamps / NS, *(values[:, k].copy() for k in range(len(fields)))]
    for array in arrays:
        array.setflags(write=False)
    t, q, *rest = arrays
    by_field = dict(zip(fields[1:], rest, strict=True))
    qd, effort = by_field.get('velocity'), by_field.get('effort')
    return ArmRun(t, q, qd, effort, wanted, rate=float(NS / np.median(np.diff(stamps))), source=directory,
                  repeated_stamps=int(np.count_nonzero(~keep)), run=run or 0, runs=tuple(runs), gaps=tuple(gaps),
                  warnings=tuple(warnings))


def read_joint_run(path: str | Path, joint: str = 'joint_6', run: int | None = None) -> JointRun:
    """Read `joint`'s samples from a bag's /joint_states (read_arm_run of that joint alone).

    A message that repeats the previous stamp (sim_node's lockstep hand-shake re-publishes t = 0) is dropped.
    Stamps that go backwards begin a new run (sim_node restarted during the recording): `run` = k reads run k
    (0 the first); None reads the longest (the last of equally long ones) and warns, listing the runs.
    """
    return read_arm_run(path, (joint,), run).joint_run(joint)
