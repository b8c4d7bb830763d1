"""Baseline joint controller laws (ROS-free), shared by pd_node and offline experiments."""

from __future__ import annotations

from dataclasses import dataclass

from irb_model.joint6 import Joint6Plant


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
