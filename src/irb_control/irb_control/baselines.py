"""The controllers the passivity-based law is compared with on the arm, behind its torque interface.

- Computed torque (inverse dynamics; Khalil and Dombre, Modeling, Identification and Control of Robots, 2002,
  §14.4): u = M(q) (q_d'' - kd q~' - kp q~) + C(q, q') q' + g(q) + f(q_d'), the model's inverse dynamics at the
  commanded acceleration, friction fed forward at the reference's speed (at the measured speed its sign flips with
  the noise at every stop). Where a joint stops, the feedback alone must then overcome the breakaway friction: it
  sticks at kp q~ ~ Fs (2e-4 rad on joint 4 in the IRB 140's cycle), which PBRC's friction at v = q_d' - lambda1 q~
  avoids. With kp = K lambda1 and kd = K + lambda2 its error dynamics, q~'' + kd q~' + kp q~ = 0 for an exact
  model, are those of the PBRC law linearised about the reference (module docstring of
  irb_control.experiments: kp = K lambda1 / ku, kd = (K + lambda2) / ku for joint 6, times M_ii for the arm).
- PD + gravity (irb_model.control.PdController with the model's g(q)), wrapped to take the same arguments.

Both see the state `lookahead` s ahead (q + q' lookahead), as the PBRC law does, and clamp to the effort limits.
Each keeps its model in `arm`; `with_model` swaps it (the load data at a pick).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from irb_model.arm import ArmModel
from irb_model.control import PdController


@dataclass(frozen=True)
class LawOutput:
    """The clamped torque and the law's raw one [N m] (n)."""

    torque: np.ndarray
    unclamped: np.ndarray


def _clamped(u: np.ndarray, limit: np.ndarray) -> LawOutput:
    u = np.where(np.isfinite(u), u, 0.0)
    return LawOutput(np.clip(u, -limit, limit), u)


class ComputedTorqueController:
    """u = ID(q, q', q_d'' - kd q~' - kp q~) of `arm` (module docstring); kp [1/s^2], kd [1/s] per joint."""

    def __init__(self, arm: ArmModel, kp: Any, kd: Any, effort_limit: Any) -> None:
        self.arm = arm
        self.kp, self.kd, self.effort_limit = (np.broadcast_to(np.asarray(x, dtype=float), (arm.n,)).copy()
                                               for x in (kp, kd, effort_limit))

    def with_model(self, arm: ArmModel) -> ComputedTorqueController:
        return ComputedTorqueController(arm, self.kp, self.kd, self.effort_limit)

    def torque(self, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray,
               lookahead: float = 0.0, dt: float = 0.0) -> LawOutput:
        if not all(np.all(np.isfinite(x)) for x in (q, qd, q_d, qd_d, qdd_d)):
            return LawOutput(np.zeros(self.arm.n), np.full(self.arm.n, np.nan))
        q = q + qd * lookahead
        acceleration = qdd_d - self.kd * (qd - qd_d) - self.kp * (q - q_d)
        tau = self.arm.inverse_dynamics(q, qd, acceleration) - self.arm.friction(qd) + self.arm.friction(qd_d)
        return _clamped(tau, self.effort_limit)


class PdGravityController:
    """PD + gravity (irb_model.control.PdController) with the torque interface of the other laws."""

    def __init__(self, pd: PdController) -> None:
        self.pd = pd
        self.arm = pd.gravity

    def with_model(self, arm: ArmModel) -> PdGravityController:
        return PdGravityController(replace(self.pd, gravity=arm))

    def torque(self, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray,
               lookahead: float = 0.0, dt: float = 0.0) -> LawOutput:
        if not all(np.all(np.isfinite(x)) for x in (q, qd, q_d, qd_d)):
            return LawOutput(np.zeros(len(q)), np.full(len(q), np.nan))
        u = self.pd.torque(q + qd * lookahead, qd, q_d, qd_d)
        return LawOutput(u, u)
