"""Baseline joint controller laws (ROS-free), shared by pd_node and offline experiments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from irb_model.joint6 import Joint6Plant

if TYPE_CHECKING:  # Pinocchio loads only where an arm is used
    from irb_model.arm import ArmModel


def clamp(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


@dataclass(frozen=True)
class PdController:
    """u = kp (q_d - q) + kd (q_d' - q') [+ (k3 g sin q + k4 g cos q)/ku], clamped to +-effort_limit.

    `gravity` is the model whose gravity term is compensated (None = no compensation).
    """

    kp: float
    kd: float
    effort_limit: float
    gravity: Joint6Plant | None = None

    def torque(self, q: float, qd: float, q_ref: float, qd_ref: float) -> float:
        u = self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        if self.gravity is not None:
            u += self.gravity.gravity(q) / self.gravity.params.ku
        return clamp(u, self.effort_limit)


@dataclass(frozen=True)
class ArmPdController:
    """u = kp (q_d - q) + kd (q_d' - q') [+ g(q) of `arm`], per joint (arrays of n), clamped to the effort limits.

    `gains(arm, bandwidth, damping)` sets kp_i = M_ii(0) w^2 and kd_i = 2 zeta w M_ii(0), w = 2 pi bandwidth:
    each joint alone behaves as a second-order loop of that bandwidth at the zero pose.
    """

    kp: np.ndarray
    kd: np.ndarray
    effort_limit: np.ndarray
    arm: ArmModel | None = None

    @classmethod
    def from_bandwidth(cls, arm: ArmModel, bandwidth: float, damping: float = 1.0,
                       gravity_compensation: bool = True) -> ArmPdController:
        if not (bandwidth > 0 and damping > 0):
            raise ValueError(f'bandwidth and damping must be > 0, got {bandwidth!r}, {damping!r}')
        omega = 2.0 * np.pi * bandwidth
        inertia = np.diag(arm.mass_matrix(np.zeros(arm.n)))
        return cls(omega**2 * inertia, 2.0 * damping * omega * inertia, np.asarray(arm.limits['effort'], float),
                   arm if gravity_compensation else None)

    def torque(self, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
        u = self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        if self.arm is not None:
            u = u + self.arm.gravity(q)
        return np.clip(u, -self.effort_limit, self.effort_limit)
