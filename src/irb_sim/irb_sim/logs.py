"""Logs as a robot's PC writes them (ROS-free): a generator of realistic identification records for tests.

The record is the arm's torque along a known motion, tau = ID(q, q', q'') + friction (irb_model.arm's inverse
dynamics, which includes the drives), sampled at the times a logger really takes its rows, with what real logs
add:

- stamps at `rate` with `jitter_share` of the steps drawn from `jitter_steps` (a PC logger at 1 kHz writing
  some steps 2-9 ms long); each row holds the values at its own stamp (the logger read them then);
- `gaps` (start, length) [s]: no row inside them (a paused logger);
- white noise on q, on the logged velocity and on the torque; the logged velocity `velocity_lag` s late (a drive's
  filtered estimate);
- a `dead_joint` whose torque channel reads 0, and per-joint `torque_scale` (a unit error: 0.01 is N cm read as
  N m).

`truth` gives the noise-free q and tau on any grid (the floor a processing rule is judged against).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

Motion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]  # t [s] -> q, qd, qdd (N, n)


@dataclass(frozen=True)
class LogOptions:
    """What the logger adds (module docstring); the defaults give a clean, uniform 1 kHz log."""

    rate: float = 1000.0
    jitter_share: float = 0.0
    jitter_steps: tuple[float, float] = (0.002, 0.009)
    gaps: tuple[tuple[float, float], ...] = ()
    position_noise: float = 0.0  # rad
    velocity_noise: float = 0.0  # rad/s
    velocity_lag: float = 0.0  # s
    torque_noise: float = 0.0  # N m
    dead_joint: int | None = None
    torque_scale: dict[int, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Log:
    """The rows: t [s], q [rad], qd [rad/s] (the logged velocity), tau [N m], each (N, n) but t (N,)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray


def stamps(duration: float, options: LogOptions, rng: np.random.Generator) -> np.ndarray:
    """The times the logger takes its rows over [0, duration] s."""
    nominal = 1.0 / options.rate
    steps = np.full(int(np.ceil(duration * options.rate)), nominal)
    late = rng.random(len(steps)) < options.jitter_share
    steps[late] = rng.uniform(*options.jitter_steps, int(np.count_nonzero(late)))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t = t[t <= duration]
    for start, length in options.gaps:
        t = t[(t < start) | (t >= start + length)]
    return t


def truth(arm, motion: Motion, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001 - ArmModel
    """Noise-free q, qd and joint torque at times t."""
    q, qd, qdd = motion(t)
    tau = np.array([arm.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    return q, qd, tau


def realistic_log(arm, motion: Motion, duration: float, options: LogOptions | None = None,  # noqa: ANN001
                  seed: int = 0) -> Log:
    """The log of `motion` on `arm` over `duration` s, as `options` say a logger writes it."""
    options = options or LogOptions()
    rng = np.random.default_rng(seed)
    t = stamps(duration, options, rng)
    q, qd, tau = truth(arm, motion, t)
    if options.velocity_lag:
        qd = motion(t - options.velocity_lag)[1]
    q = q + options.position_noise * rng.standard_normal(q.shape)
    qd = qd + options.velocity_noise * rng.standard_normal(qd.shape)
    tau = tau + options.torque_noise * rng.standard_normal(tau.shape)
    for joint, scale in options.torque_scale.items():
        tau[:, joint] *= scale
    if options.dead_joint is not None:
        tau[:, options.dead_joint] = 0.0
    return Log(t, q, qd, tau)
