"""The command side every robot interface shares (ROS-free): declared command modes, the checks, the watchdog and
the safe command, written once.

ros2_control keeps a controller apart from the hardware it drives: the hardware declares the command interfaces
it executes, and the controller never knows whether it talks to a simulator or to a robot. Here the simulator
(sim_node: effort) and the ABB EGM driver (egm_driver_node: position with a speed reference) are the two
implementations of `Hardware`, and both pass every command through one `CommandGuard`:

1. A command carries the hardware's required mode and only modes it declares: an effort command sent to EGM is
   refused, with what the hardware executes in the reason.
2. One finite value per joint; positions within the working range and speeds within the speed limits, else the
   command is rejected with the reason and the previous one stays in force. Efforts are not limited here: a drive
   saturates its torque (in the simulator, PlantSimulator.saturate at the description's limits).
3. A command older than `timeout` (the watchdog) is stale: the safe command applies, latched until a fresh command
   arrives. Effort: zero torque. Position: hold, at zero speed, the positions the caller gave at the moment the
   command went stale (the EGM session gives its last answer).
4. After `stop()` only the safe command is given, whatever arrives: the final command at shutdown (the EGM driver
   holds the robot with it; the simulator has nothing to leave in a state when it stops: it stops stepping).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from irb_model.errors import InputError

_all = np.logical_and.reduce  # ndarray.all() goes through a Python wrapper: 2 us a call, 4 calls a command


class CommandMode(Enum):
    """ros2_control's standard command interfaces."""

    EFFORT = 'effort'  # N m
    POSITION = 'position'  # rad
    VELOCITY = 'velocity'  # rad/s

    __hash__ = object.__hash__  # members are singletons; Enum's own hash is Python code, on every command's path


class CommandRejectedError(InputError):
    """A command that must not reach the hardware; the message says why."""


@dataclass(frozen=True)
class JointLimits:
    """Working range lower/upper [rad] and speed limit [rad/s] of each commanded joint (inf where none)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:
        if not len(self.lower) == len(self.upper) == len(self.velocity):
            raise InputError('one lower, upper and velocity limit per joint')
        if np.any(np.asarray(self.lower) >= np.asarray(self.upper)) or not np.all(np.asarray(self.velocity) > 0):
            raise InputError('limits need lower < upper and velocity > 0')

    @classmethod
    def unbounded(cls, n: int) -> JointLimits:
        return cls(np.full(n, -math.inf), np.full(n, math.inf), np.full(n, math.inf))

    def select(self, indices: Sequence[int]) -> JointLimits:
        """The limits of the joints at `indices` (the commanded ones of a description's six)."""
        index = np.asarray(indices, dtype=int)
        return JointLimits(np.asarray(self.lower)[index], np.asarray(self.upper)[index],
                           np.asarray(self.velocity)[index])


@runtime_checkable
class Hardware(Protocol):
    """What a robot interface declares: the joints it takes commands for (in command order), the modes it
    executes (the first is required in every command), and the limits the guard enforces."""

    joints: tuple[str, ...]
    command_modes: tuple[CommandMode, ...]
    limits: JointLimits


class Command(NamedTuple):
    """What the hardware executes now, in `joints` order: the modes it declared (None for modes not declared);
    `fresh` is False for the safe command (stale, none yet, or stopped); `stamp` [s, the caller's clock] is when a
    fresh command was submitted (a position with a speed is a point moving at that speed from then on)."""

    effort: np.ndarray | None
    position: np.ndarray | None
    velocity: np.ndarray | None
    fresh: bool
    stamp: float = -math.inf


@dataclass
class GuardStats:
    accepted: int = 0
    rejected: int = 0
    last_rejection: str = ''
    safe_cycles: int = 0  # calls of `command` that gave the safe command (the watchdog's count)


class CommandGuard:
    """Rules 1-4 of this module for one `Hardware`; `now` is the caller's clock in seconds (the simulator's time,
    or the PC's monotonic clock for a robot)."""

    def __init__(self, hardware: Hardware, timeout: float) -> None:
        if not hardware.command_modes:
            raise InputError('a hardware declares at least one command mode')
        if not timeout > 0:
            raise InputError(f'the command timeout must be > 0 s, got {timeout!r}')
        self.joints = tuple(hardware.joints)
        self.modes = tuple(hardware.command_modes)
        self.limits = hardware.limits
        self.timeout = float(timeout)
        self.n = len(self.joints)
        if len(self.limits.lower) != self.n:
            raise InputError(f'{len(self.limits.lower)} joint limits for {self.n} joints')
        self.stats = GuardStats()
        self.stopped = False
        self._values: dict[CommandMode, np.ndarray] | None = None
        self._time = -math.inf
        self._hold: np.ndarray | None = None  # the position held while the command is stale
        self._zeros = np.zeros(self.n)

    def submit(self, values: Mapping[CommandMode, Sequence[float] | np.ndarray | None], now: float) -> None:
        """Take a command (rules 1-2), or raise CommandRejectedError and keep the previous one. After `stop()` a
        command is still checked (and counted) but never takes effect."""
        try:
            checked = self._check(values)
        except CommandRejectedError as rejection:
            self.stats.rejected += 1
            self.stats.last_rejection = str(rejection)
            raise
        self.stats.accepted += 1
        if not self.stopped:
            self._values, self._time, self._hold = checked, now, None

    def require_mode(self, mode: CommandMode) -> None:
        """CommandRejectedError unless the hardware executes `mode` (rule 1 alone: nothing counted or kept)."""
        if mode not in self.modes:
            raise CommandRejectedError(f'{mode.value} commands cannot be executed here: this hardware executes '
                                       f'{" and ".join(m.value for m in self.modes)}')

    def command(self, now: float, positions: Sequence[float] | np.ndarray | None = None) -> Command:
        """The fresh command, or the safe one (rules 3-4); `positions` [rad] are where the joints are, needed by
        position hardware at the moment a command goes stale (the hold is latched then)."""
        values = self._values
        if not self.stopped and values is not None and now - self._time <= self.timeout:
            return Command(values.get(CommandMode.EFFORT), values.get(CommandMode.POSITION),
                           values.get(CommandMode.VELOCITY), True, self._time)
        self.stats.safe_cycles += 1
        self._values = None  # a stale command never comes back
        return self._safe(positions)

    def _safe(self, positions: Sequence[float] | np.ndarray | None) -> Command:
        """Zero effort; hold position (latched at the first call after the command went stale) at zero speed."""
        position = None
        if CommandMode.POSITION in self.modes:
            if self._hold is None:
                if positions is None:
                    raise InputError('a position hardware needs the joint positions to hold')
                self._hold = np.array(positions, dtype=float)
            position = self._hold
        return Command(self._zeros if CommandMode.EFFORT in self.modes else None, position,
                       self._zeros if CommandMode.VELOCITY in self.modes else None, False)

    def reset(self) -> None:
        """Forget the command and the hold (the hardware restarted, or a robot session ended)."""
        self._values, self._hold, self._time = None, None, -math.inf

    def stop(self) -> None:
        """From now on the safe command only (rule 4)."""
        self.stopped = True
        self._values = None

    @property
    def holding(self) -> bool:
        """The safe command is in force (a stale command, none yet, or stopped)."""
        return self._values is None

    def _check(self, values: Mapping[CommandMode, Sequence[float] | np.ndarray | None]) -> dict[CommandMode,
                                                                                              np.ndarray]:
        """Rules 1-2 (on every command of a 1 kHz or 250 Hz stream: the failure's details only on failure)."""
        for mode, value in values.items():
            if value is not None and len(value) > 0:
                self.require_mode(mode)
        checked: dict[CommandMode, np.ndarray] = {}
        for mode in self.modes:
            value = values.get(mode)
            if value is None or len(value) == 0:
                if mode is self.modes[0]:
                    raise CommandRejectedError(
                        f'expected {self.n} {mode.value} values for {list(self.joints)}, got 0')
                checked[mode] = self._zeros.copy()  # an optional mode not given: a position without its speed
                continue
            array = np.array(value, dtype=float)
            if array.shape != (self.n,):
                raise CommandRejectedError(
                    f'expected {self.n} {mode.value} values for {list(self.joints)}, got {len(value)}')
            if not _all(np.isfinite(array)):
                k = int(np.flatnonzero(~np.isfinite(array))[0])
                raise CommandRejectedError(f'{mode.value} for {self.joints[k]} is {float(array[k])!r}')
            checked[mode] = array
        limits = self.limits
        q = checked.get(CommandMode.POSITION)
        if q is not None and not (_all(q >= limits.lower) and _all(q <= limits.upper)):
            k = int(np.flatnonzero((q < limits.lower) | (q > limits.upper))[0])
            raise CommandRejectedError(f'{self.joints[k]} at {q[k]:.4g} rad outside the working range '
                                       f'[{limits.lower[k]:.4g}, {limits.upper[k]:.4g}]')
        qd = checked.get(CommandMode.VELOCITY)
        if qd is not None and not _all(np.abs(qd) <= limits.velocity):
            k = int(np.flatnonzero(np.abs(qd) > limits.velocity)[0])
            raise CommandRejectedError(f'{self.joints[k]} speed {qd[k]:.4g} rad/s above its limit '
                                       f'{limits.velocity[k]:.4g}')
        return checked
