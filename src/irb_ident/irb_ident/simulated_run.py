"""Simulated excitation runs (ROS-free, no ROS graph): the plant tracks an excitation reference in closed loop
under a baseline PD controller, as irb-excite runs it and the arm's instrumental variables simulate it.

Sample k is taken exactly as sim_node + pd_node do it in lockstep: the measured state at t_k is answered by
u_k = PD(state_k, reference(t_k)), which the plant holds over [t_k, t_k+1). The record follows JointState's
convention: the effort stored with state k is the torque applied over the step that led to it, u_{k-1}
(u_{-1} = 0). One joint (the thesis's joint-6 plant, floats) or a whole arm (PlantSimulator over ArmPlant,
arrays of n per sample).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from irb_model.control import PdController
from irb_model.simulator import Joint6SimConfig, PlantSimulator, build_joint6_simulator

__all__ = ['ExcitationRecord', 'nominal_feedforward', 'run_excitation', 'track']

Reference = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class ExcitationRecord:
    """What a recording of the run holds: stamps t [s], measured q [rad], q' [rad/s], effort u [N m]
    (JointState convention), and the reference q_d, q_d', q_d''."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray


def run_excitation(config: Joint6SimConfig, reference: Reference, duration: float, controller: PdController,
                   progress: Callable[[float], None] | None = None) -> ExcitationRecord:
    """Simulate `duration` s of closed-loop tracking; `progress(fraction)` is called about 20 times."""
    steps = round(duration / config.dt)
    t = np.arange(steps + 1) * config.dt
    return track(build_joint6_simulator(config), t, reference(t), controller, progress=progress)


def nominal_feedforward(arm, reference: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """The model's inverse dynamics along the reference less its gravity (the PD + gravity loop adds g(q)): the
    feed-forward torque (N, n) irb-excite --feedforward adds."""
    return np.array([arm.inverse_dynamics(*point) - arm.gravity(point[0]) for point in zip(*reference, strict=True)])


def track(sim: PlantSimulator, t: np.ndarray, reference: tuple[np.ndarray, np.ndarray, np.ndarray],
          controller: PdController, feedforward: np.ndarray | None = None,
          progress: Callable[[float], None] | None = None) -> ExcitationRecord:
    """Closed-loop tracking of `reference` (q_d, q_d', q_d'' at the stamps t, spaced by sim.dt) from the state
    `sim` holds: u_k = controller(state_k, reference_k) [+ feedforward[k]], clamped to the controller's limit.
    One joint: (N,) arrays; n joints: (N, n)."""
    q_ref, qd_ref, qdd_ref = reference
    steps = len(t) - 1
    shape = np.shape(q_ref)
    q, qd, u = np.empty(shape), np.empty(shape), np.empty(shape)
    q_ref_list, qd_ref_list = (q_ref.tolist(), qd_ref.tolist()) if sim.scalar else (q_ref, qd_ref)
    limit = controller.effort_limit
    report_every = max(1, steps // 20)
    measured = sim.measure()  # then each step's with it (one compiled call for an arm)
    for k in range(steps + 1):
        u[k] = sim.applied_effort
        q[k], qd[k] = measured
        if k == steps:
            break
        command = controller.torque(q[k], qd[k], q_ref_list[k], qd_ref_list[k])
        if feedforward is not None:
            command = np.clip(command + feedforward[k], -limit, limit)
        measured = sim.step_measured(command)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    return ExcitationRecord(t, q, qd, u, q_ref, qd_ref, qdd_ref)
