"""The controller and the simulated joint or arm in one loop without ROS: sampled, zero-order hold (as sim_node).

For unit tests and quick studies; `irb-experiments` runs the same loop over DDS with the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irb_control.pbrc import PassivityBasedController
from irb_model.grasp import LOST, GraspedPayloadPlant
from irb_model.simulator import PlantSimulator
from irb_model.trajectories import Reference


@dataclass(frozen=True)
class ClosedLoopRun:
    """t [s], true q [rad] and q_d [rad] per step ((steps,) for one joint, (steps, n) for n), and when the payload
    was lost (None = held or none)."""

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    lost_at: float | None

    @property
    def error(self) -> np.ndarray:
        """q~ = q - q_d (eq. 4.7)."""
        return self.q - self.q_d


def run_closed_loop(sim: PlantSimulator, controller: PassivityBasedController, reference: Reference,
                    duration: float, lookahead: float | None = None) -> ClosedLoopRun:
    """Track `reference` (t -> q_d, q_d', q_d'': floats for one joint, arrays of n for an arm) for `duration` s;
    the law sees the measured state and the reference `lookahead` ahead (default half a step, as pbrc_node)."""
    lookahead = 0.5 * sim.dt if lookahead is None else lookahead
    steps = round(duration / sim.dt)
    q, q_d = np.empty((steps, *np.shape(sim.position))), np.empty((steps, *np.shape(sim.position)))
    grasp = sim.plant if isinstance(sim.plant, GraspedPayloadPlant) else None
    lost_at = None
    for k in range(steps):
        t = k * sim.dt
        q[k], q_d[k] = sim.position, reference(t)[0]
        if grasp is not None and lost_at is None and grasp.phase == LOST:
            lost_at = t
        measured_q, measured_qd = sim.measure()
        target = reference(t + lookahead)
        sim.step(controller.torque(measured_q, measured_qd, *target, lookahead, sim.dt).torque)
    return ClosedLoopRun(np.arange(steps) * sim.dt, q, q_d, lost_at)
