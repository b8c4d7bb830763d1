"""Byte templates: batches of messages of one shape packed and unpacked with numpy, not one by one.

Messages of one shape (the same joint names and array lengths, frame id) differ only in the bytes of their stamp
and float64 values, so a batch is packed (`CdrLayout.pack`: the offline writers), unpacked (`CdrLayout.unpack`:
read_arm_run) and checked for decodability (`undecodable`: bag_info, recover_bag) through the byte template of
its shape instead of one rosbags (de)serialization per message. A message of another shape just does not match
the template and takes the typestore's way.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from irb_bags.cdr import (
    COMMANDS,
    DECODE_ERRORS,
    JOINT_STATES,
    NS,
    REFERENCE,
    TOPICS,
    TYPESTORE,
    float64_array_cdr,
    joint_state_cdr,
    joint_trajectory_cdr,
)
from irb_bags.errors import one_line

_STAMP_SENTINEL = (1_522_771_350, 987_654_321)  # (sec, nanosec) with bytes no other field of ours contains


def _float_sentinel(index: int) -> bytes:
    return bytes([0xA7, index & 0xFF, index >> 8, 0xE3, 0x91, 0x2B, 0xD4, 0x41])  # a finite double


def _find_once(template: bytes, pattern: bytes) -> int:
    if template.count(pattern) != 1:
        raise RuntimeError(f'sentinel {pattern.hex()} not unique in a CDR template')
    return template.index(pattern)


class CdrLayout:
    """Where the header stamp and each float64 value sit in the CDR bytes of one message shape.

    `build(stamp_ns, values)` makes a message of the shape; it is called once with sentinel values to find the
    byte offsets. All other bytes (encapsulation, names, lengths, padding) are the same in every message of the
    shape, which `unpack` checks.
    """

    def __init__(self, build: Callable[[int, np.ndarray], bytes], n_values: int, stamped: bool) -> None:
        sentinels = [_float_sentinel(k) for k in range(n_values)]
        values = np.frombuffer(b''.join(sentinels), '<f8')
        sec, nanosec = _STAMP_SENTINEL
        template = build(sec * NS + nanosec if stamped else 0, values)
        columns = [_find_once(template, s) + np.arange(8) for s in sentinels]
        self.value_columns = np.concatenate(columns) if columns else np.zeros(0, int)
        self.stamp_columns = (np.concatenate([_find_once(template, struct.pack('<i', sec)) + np.arange(4),
                                              _find_once(template, struct.pack('<I', nanosec)) + np.arange(4)])
                              if stamped else None)
        self.size = len(template)
        self.n_values = n_values
        self.template = np.frombuffer(template, np.uint8)
        fixed = np.ones(self.size, bool)
        fixed[self.value_columns] = False
        if self.stamp_columns is not None:
            fixed[self.stamp_columns] = False
        self.fixed_columns = np.flatnonzero(fixed)

    def pack(self, values: np.ndarray, stamps_ns: np.ndarray | None = None) -> list[bytes]:
        """One message per row of `values` (n x n_values), stamped with `stamps_ns` (n)."""
        n = len(values)
        rows = np.tile(self.template, (n, 1))
        rows[:, self.value_columns] = np.ascontiguousarray(values, '<f8').view(np.uint8).reshape(n, -1)
        if self.stamp_columns is not None:
            sec, nanosec = np.divmod(np.asarray(stamps_ns, np.int64), NS)
            stamp = np.column_stack([sec.astype('<i4'), nanosec.astype('<u4').view('<i4')])
            rows[:, self.stamp_columns] = stamp.view(np.uint8).reshape(n, 8)
        data = rows.tobytes()
        return [data[k * self.size:(k + 1) * self.size] for k in range(n)]

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Which rows of CDR bytes (n x size) have this shape: such a message decodes, whatever its values."""
        return (rows[:, self.fixed_columns] == self.template[self.fixed_columns]).all(axis=1)

    def unpack(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For rows of CDR bytes (n x size): which have this shape, their stamps [ns] and values (n x n_values)."""
        n = len(rows)
        matches = self.matches(rows)
        values = np.ascontiguousarray(rows[:, self.value_columns]).view('<f8').reshape(n, self.n_values)
        stamps = np.zeros(n, np.int64)
        if self.stamp_columns is not None:
            stamp = np.ascontiguousarray(rows[:, self.stamp_columns]).view('<i4').reshape(n, 2)
            stamps = stamp[:, 0].astype(np.int64) * NS + stamp[:, 1].view('<u4')
        return matches, stamps, values


@lru_cache(maxsize=16)
def joint_state_layout(names: tuple[str, ...], sizes: tuple[int, int, int], frame_id: str = '') -> CdrLayout:
    """JointState with `names` and (position, velocity, effort) lengths `sizes`; values in that order."""
    n_position, n_velocity, _ = sizes

    def build(stamp_ns: int, v: np.ndarray) -> bytes:
        split = n_position + n_velocity
        return joint_state_cdr(stamp_ns, names, v[:n_position], v[n_position:split], v[split:], frame_id)

    return CdrLayout(build, sum(sizes), stamped=True)


@lru_cache(maxsize=16)
def float64_array_layout(n: int) -> CdrLayout:
    """Float64MultiArray of `n` values (an empty layout)."""
    return CdrLayout(lambda _stamp, v: float64_array_cdr(v), n, stamped=False)


@lru_cache(maxsize=16)
def joint_trajectory_layout(joint_names: tuple[str, ...]) -> CdrLayout:
    """One point: positions, velocities, accelerations of each joint, in that order."""
    n = len(joint_names)
    return CdrLayout(lambda stamp, v: joint_trajectory_cdr(stamp, joint_names, v[:n], v[n:2 * n], v[2 * n:]),
                     3 * n, stamped=True)


def _layout_like(msgtype: str, msg: Any) -> CdrLayout | None:
    """The byte template of messages shaped like the deserialized `msg`, for the suite's three types (one with
    another shape, e.g. a frame id or a second trajectory point, just does not match it)."""
    if msgtype == TOPICS[JOINT_STATES]:
        sizes = (len(msg.position), len(msg.velocity), len(msg.effort))
        return joint_state_layout(tuple(msg.name), sizes, msg.header.frame_id)
    if msgtype == TOPICS[COMMANDS]:
        return float64_array_layout(len(msg.data))
    if msgtype == TOPICS[REFERENCE]:
        return joint_trajectory_layout(tuple(msg.joint_names))
    return None


def undecodable(datas: Sequence[bytes], msgtype: str) -> list[tuple[int, str]]:
    """Which of `datas` (CDR bytes of `msgtype`) do not deserialize with the typestore, and why (one line).

    Messages shaped like the first decodable one are checked in bulk against its byte template (all its bytes
    but the stamp and float64 values); the others are deserialized one by one.
    """
    bad: list[tuple[int, str]] = []
    layout = None
    for k, data in enumerate(datas):
        try:
            layout = _layout_like(msgtype, TYPESTORE.deserialize_cdr(data, msgtype))
            break
        except DECODE_ERRORS as error:
            bad.append((k, one_line(error)))
    rest = np.arange(len(bad) + 1, len(datas))
    if layout is not None and len(rest):
        same = rest[np.fromiter((len(datas[k]) for k in rest), np.int64, len(rest)) == layout.size]
        rows = np.frombuffer(b''.join(datas[k] for k in same), np.uint8).reshape(len(same), layout.size)
        rest = np.setdiff1d(rest, same[layout.matches(rows)], assume_unique=True)
    for k in rest.tolist():
        try:
            TYPESTORE.deserialize_cdr(datas[k], msgtype)
        except DECODE_ERRORS as error:
            bad.append((k, one_line(error)))
    return bad
