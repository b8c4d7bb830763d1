"""Baseline joint controller law (ROS-free), shared by pd_node, excitation and offline experiments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from irb_model.errors import InputError

if TYPE_CHECKING:  # Pinocchio loads only where an arm is used
    from irb_model.arm import ArmModel


def clamp(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


class GravityModel(Protocol):
    """Anything that knows the torque holding the joints against gravity: Joint6Plant (eq. 3.11), ArmModel."""

    def gravity_torque(self, q: Any) -> Any: ...


@dataclass(frozen=True)
class PdController:
    """u = kp (q_d - q) + kd (q_d' - q') [+ gravity.gravity_torque(q)], clamped to +-effort_limit.

    One law for one joint (floats: the joint-6 thesis PD) and for n (numpy arrays of gains and limits, one per
    joint). `gravity` is the model whose gravity term is compensated (None = no compensation).
    """

    kp: Any
    kd: Any
    effort_limit: Any
    gravity: GravityModel | None = None

    @classmethod
    def from_bandwidth(cls, arm: ArmModel, bandwidth: float, damping: float = 1.0,
                       gravity_compensation: bool = True) -> PdController:
        """kp_i = M_ii(0) w^2, kd_i = 2 zeta w M_ii(0), w = 2 pi bandwidth: each joint of `arm` alone a second-order
        loop of that bandwidth at the zero pose; limits from the arm's effort limits."""
        if not (bandwidth > 0 and damping > 0):
            raise InputError(f'bandwidth and damping must be > 0, got {bandwidth!r}, {damping!r}')
        omega = 2.0 * np.pi * bandwidth
        inertia = np.diag(arm.mass_matrix(np.zeros(arm.n)))
        return cls(omega**2 * inertia, 2.0 * damping * omega * inertia, np.asarray(arm.limits['effort'], float),
                   arm if gravity_compensation else None)

    def torque(self, q: Any, qd: Any, q_ref: Any, qd_ref: Any) -> Any:
        u = self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        if self.gravity is not None:
            u += self.gravity.gravity_torque(q)
        if isinstance(u, float):
            return clamp(u, self.effort_limit)
        return np.clip(u, -self.effort_limit, self.effort_limit)
