"""Fixed-step RK4 with a zero-order-hold input, and the plant interface it integrates."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, TypeVar

import numpy as np

# A state component is a float for a one-joint plant (fast scalar path) or a numpy array for n joints.
State = TypeVar('State', float, np.ndarray)


class Plant(Protocol):
    """A joint-space rigid-body plant q'' = f(q, q', tau).

    `joint_names` are the joints it simulates (REP 103 names, e.g. ('joint_6',)); q, q' and tau hold one value per
    joint in that order, as floats when there is one joint and as numpy arrays otherwise. The same interface
    carries the six-joint model: only the representation of a state component changes.
    """

    joint_names: tuple[str, ...]

    def acceleration(self, q: State, qd: State, tau: State) -> State:
        """q'' for position q [rad], velocity q' [rad/s] and joint torque tau [N m]."""
        ...

    def advance(self, dt: float, q: State, qd: State, tau: State) -> None:
        """Advance internal processes (disturbances, a slipping grasp) over the step about to be integrated from
        state (q, q') with torque tau; called once per integration step, before it."""
        ...


def rk4_step(acceleration: Callable[[State, State, State], State], q: State, qd: State, tau: State,
             dt: float) -> tuple[State, State]:
    """One classical Runge-Kutta step of q'' = acceleration(q, q', tau) with tau held over the step (ZOH).

    Local error O(dt^5), global error O(dt^4) for smooth right-hand sides. Works on floats and numpy arrays.
    """
    half = 0.5 * dt
    a1 = acceleration(q, qd, tau)
    q2 = q + half * qd
    v2 = qd + half * a1
    a2 = acceleration(q2, v2, tau)
    q3 = q + half * v2
    v3 = qd + half * a2
    a3 = acceleration(q3, v3, tau)
    q4 = q + dt * v3
    v4 = qd + dt * a3
    a4 = acceleration(q4, v4, tau)
    sixth = dt / 6.0
    return (q + sixth * (qd + 2.0 * (v2 + v3) + v4),
            qd + sixth * (a1 + 2.0 * (a2 + a3) + a4))


def integrate(plant: Plant, q0: State, qd0: State, torques: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the plant over a sequence of ZOH torques; returns q and q' at t = 0, dt, ..., len(torques) dt."""
    steps = len(torques)
    q_out = np.empty((steps + 1, *np.shape(q0)))
    qd_out = np.empty_like(q_out)
    q, qd = q0, qd0
    q_out[0], qd_out[0] = q, qd
    values = torques.tolist() if np.ndim(q0) == 0 else torques
    for k in range(steps):
        plant.advance(dt, q, qd, values[k])
        q, qd = rk4_step(plant.acceleration, q, qd, values[k], dt)
        q_out[k + 1], qd_out[k + 1] = q, qd
    return q_out, qd_out
