"""Which datagrams reach the EGM session, and when they arrived (ROS-free).

A driver on a plant network receives whatever anyone sends to its port. `EgmLink.accept` lets through only what
the configured controller sends, complete and physically possible; everything else is counted (never answered,
never published) in the EGM thread itself, without logging per datagram (a log call costs a millisecond: a flood
of them delays every answer):

1. **One controller.** Only datagrams from `controller_address` (and `controller_port`, when not 0) are read.
   With `controller_port` 0 the session belongs to the first source port it hears from that address until that
   source has been silent for `new_session_gap`; another port then takes over as a new session (a controller
   restarting sends from a new ephemeral port). Everything else is `foreign`.
2. **Complete messages.** A datagram that is no complete EgmRobot (undecodable, truncated, another message type,
   another number of joints) is `unusable`: it never changes the session's state.
3. **Possible feedback.** Feedback outside the robot's working range by more than `feedback_margin` is
   `out_of_range` (reported as an ERROR): not answered, not published.

`ControllerClock` maps the controller's time onto the PC's clock, never backwards; `receive` reads a datagram with
the kernel's receive time stamp, so an answer's time counts the wait in the socket's queue too.
"""

from __future__ import annotations

import ipaddress
import math
import socket
import struct
import time
from dataclasses import dataclass

import numpy as np

from irb_driver.egm import EgmError, RobotFrame, parse_robot
from irb_driver.session import EgmSession
from irb_model.errors import InputError

# Linux's SO_TIMESTAMPNS (asm-generic/socket.h; Python does not name it): a struct timespec of CLOCK_REALTIME with
# each datagram, as the ancillary message SCM_TIMESTAMPNS of the same number.
SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct('@qq')


@dataclass
class LinkStats:
    foreign: int = 0
    unusable: int = 0
    out_of_range: int = 0
    last_foreign: str = ''
    last_unusable: str = ''
    last_out_of_range: str = ''


def check_address(name: str, value: str) -> str:
    """`value` as a dotted IPv4 address (InputError with one line otherwise)."""
    try:
        return str(ipaddress.IPv4Address(value))
    except ValueError:
        raise InputError(f'{name} must be an IPv4 address such as 192.168.125.1, got {value!r}') from None


class EgmLink:
    """Rules 1-3 of this module in front of one `EgmSession`."""

    def __init__(self, session: EgmSession, controller_address: str, controller_port: int = 0,
                 feedback_margin: float = 0.1) -> None:
        if not 0 <= controller_port <= 65535 or not feedback_margin >= 0:
            raise InputError('controller_port must be 0..65535 and feedback_margin >= 0')
        self.session = session
        self.address = check_address('controller_address', controller_address)
        self.port = controller_port
        self.lowest = np.asarray(session.limits.lower, float) - feedback_margin
        self.highest = np.asarray(session.limits.upper, float) + feedback_margin
        self.margin = feedback_margin
        self.stats = LinkStats()
        self.owner: tuple[str, int] | None = None
        self.owner_seen = -math.inf  # s, the caller's clock

    def accept(self, data: bytes, source: tuple[str, int], now: float) -> RobotFrame | None:
        """The EgmRobot in `data` from `source` (host, port) received at `now` [s], or None: not the session's."""
        stats = self.stats
        host, port = source[0], source[1]
        owner = self.owner
        if host != self.address or (self.port and port != self.port) or (
                owner is not None and (host, port) != owner
                and now - self.owner_seen <= self.session.settings.new_session_gap):
            stats.foreign += 1
            stats.last_foreign = f'{host}:{port}'
            return None
        try:
            frame = parse_robot(data)
        except EgmError as error:
            stats.unusable += 1
            stats.last_unusable = str(error)
            return None
        positions = frame.positions
        if len(positions) != self.session.n:
            stats.unusable += 1
            stats.last_unusable = f'{len(positions)} joints in the feedback, the robot has {self.session.n}'
            return None
        q = np.asarray(positions)
        if not (np.all(q >= self.lowest) and np.all(q <= self.highest)):
            k = int(np.flatnonzero((q < self.lowest) | (q > self.highest))[0])
            stats.out_of_range += 1
            stats.last_out_of_range = (
                f'{self.session.joints[k]} feedback {q[k]:.6g} rad, outside the working range '
                f'[{self.session.limits.lower[k]:.4g}, {self.session.limits.upper[k]:.4g}] by more than '
                f'{self.margin:g} rad')
            return None
        if (host, port) != owner:
            if owner is not None:
                self.session.end(f'a new source {host}:{port} (the previous one, port {owner[1]}, silent)')
            self.owner = (host, port)
        self.owner_seen = now
        return frame


class ControllerClock:
    """The controller's time stamps on the PC's clock: controller time plus the smallest offset seen between the
    two clocks (the lower envelope of arrival - controller time, which network and scheduling delays only raise),
    so stamps step by the controller's cycle however the messages arrive. A controller clock that goes back (a
    restart, a clock step) re-anchors the offset at that message's arrival; a stamp never goes back or repeats."""

    def __init__(self) -> None:
        self.offset: int | None = None  # ns
        self.last_controller: int | None = None
        self.last_stamp: int | None = None

    def peek(self, controller_ns: int, arrival_ns: int) -> int:
        """The stamp a message of `controller_ns` stands for with the offset as it is (`arrival_ns` before the
        first message), the clock left unchanged: the controller cycle's time on the PC's clock, free of the jitter
        of the message's arrival."""
        return arrival_ns if self.offset is None else controller_ns + self.offset

    def stamp(self, controller_ns: int, arrival_ns: int) -> tuple[int, float]:
        """(stamp [ns], lag [s]: how much later than the lower envelope it came)."""
        delta = arrival_ns - controller_ns
        went_back = self.last_controller is not None and controller_ns < self.last_controller
        if self.offset is None or delta < self.offset or went_back:
            self.offset = delta
        self.last_controller = controller_ns
        stamp = controller_ns + self.offset
        if self.last_stamp is not None and stamp <= self.last_stamp:
            stamp = self.last_stamp + 1
        self.last_stamp = stamp
        return stamp, (delta - self.offset) * 1e-9


def enable_receive_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel for each datagram's receive time (False where the system does not give it)."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def receive(sock: socket.socket, size: int = 65536) -> tuple[bytes, tuple[str, int], int]:
    """(data, source, arrival [ns, CLOCK_REALTIME]): the kernel's receive time stamp when the socket has them
    (enable_receive_timestamps), else the time it was read."""
    data, ancillary, _flags, source = sock.recvmsg(size, socket.CMSG_SPACE(_TIMESPEC.size))
    for level, kind, value in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(value) >= _TIMESPEC.size:
            seconds, nanoseconds = _TIMESPEC.unpack_from(value)
            return data, source, seconds * 1_000_000_000 + nanoseconds
    return data, source, time.time_ns()
