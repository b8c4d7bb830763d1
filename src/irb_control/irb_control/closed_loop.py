"""The controller and the simulated joint or arm in one loop without ROS: sampled, zero-order hold (as sim_node).

For unit tests and quick studies; `irb-experiments` runs the same loop over DDS with the nodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from irb_model.grasp import LOST, GraspedPayloadPlant
from irb_model.simulator import PlantSimulator
from irb_model.trajectories import Reference


@dataclass(frozen=True)
class ClosedLoopRun:
    """t [s], true q [rad], q_d [rad] and the applied (saturated) torque [N m] per step ((steps,) for one joint,
    (steps, n) for n), and when the payload was lost (None = held or none)."""

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    lost_at: float | None
    torque: np.ndarray | None = None

    @property
    def error(self) -> np.ndarray:
        """q~ = q - q_d (eq. 4.7)."""
        return self.q - self.q_d


Hook = Callable[[int, float, PlantSimulator, Any], Any]


def run_closed_loop(sim: PlantSimulator, controller: Any, reference: Reference | Callable, duration: float,
                    lookahead: float | None = None, hook: Hook | None = None) -> ClosedLoopRun:
    """Track `reference` (t -> q_d, q_d', q_d'': floats for one joint, arrays of n for an arm) for `duration` s;
    the law (anything with PassivityBasedController's `torque`) sees the measured state and the reference
    `lookahead` ahead (default half a step, as pbrc_node). `hook(k, t, sim, controller)`, called before step k,
    may change the plant (a payload attached, a process force) and returns the controller for the step (the same,
    or one with new load data). A reference with `sample` is sampled at all steps at once."""
    lookahead = 0.5 * sim.dt if lookahead is None else lookahead
    steps = round(duration / sim.dt)
    times = np.arange(steps) * sim.dt
    shape = (steps, *np.shape(sim.position))
    q, q_d, torque = np.empty(shape), np.empty(shape), np.empty(shape)
    if hasattr(reference, 'sample'):
        desired = reference.sample(times)[0]
        ahead = [x.tolist() if sim.scalar else x for x in reference.sample(times + lookahead)]
        targets = [tuple(x[k] for x in ahead) for k in range(steps)] if sim.scalar else list(zip(*ahead, strict=True))
    else:
        desired = np.array([reference(t)[0] for t in times])
        targets = [reference(t + lookahead) for t in times]
    grasp = sim.plant if isinstance(sim.plant, GraspedPayloadPlant) else None
    lost_at = None
    # then each step's with it (one compiled call for an arm): a step's command uses the measurement taken at the
    # end of the step before, so a hook that changes the measurement options acts from the next step on
    measured_q, measured_qd = sim.measure()
    for k in range(steps):
        t = k * sim.dt
        q[k], q_d[k] = sim.position, desired[k]
        if grasp is not None and lost_at is None and grasp.phase == LOST:
            lost_at = t
        if hook is not None:
            controller = hook(k, t, sim, controller)
        command = controller.torque(measured_q, measured_qd, *targets[k], lookahead, sim.dt).torque
        measured_q, measured_qd = sim.step_measured(command)
        torque[k] = sim.applied_effort
    return ClosedLoopRun(times, q, q_d, lost_at, torque)
