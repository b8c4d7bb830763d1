"""Instrumental variables for the whole arm (the thesis's theta_2, eq. 3.18 with instruments, generalised).

In closed loop the measured q carries the noise the controller fed back, so W(q) is correlated with the torque
noise and least squares is biased. The instruments are the regressor of a simulated twin: the identified arm
(the realisable standard set of the consistent estimate) under the same controller tracking the same reference,
noise-free; its W_sim is processed exactly like the measured W (same cut-off, rate, edges and rows), and

    theta_iv = (Z^T W)^-1 Z^T y,   Z = W_sim,   Cov = sigma^2 (Z^T W)^-1 Z^T Z (W^T Z)^-1

(Gautier, Janot and Vandanjon 2013, IDIM-IV). Unlike joint 6's theta_2 (open loop driven by the measured torque,
which diverges for an arm under gravity), the twin runs the experiment's own loop, so the correction is complete.
LoopSpec is the loop a bag was recorded under (irb-excite's trajectory file, its PD + gravity), on the record's grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from irb_ident.arm.estimators import Estimate, consistent
from irb_ident.arm.processing import ArmSignals, ProcessingOptions, Regression, regression
from irb_ident.arm.trajectory_file import load_trajectory
from irb_ident.simulated_run import nominal_feedforward, track
from irb_model.arm import ArmModel
from irb_model.arm_plant import ArmPlant
from irb_model.control import PdController
from irb_model.errors import InputError
from irb_model.simulator import PlantSimulator


@dataclass(frozen=True)
class ClosedLoop:
    """What ran during the experiment, on the record's time grid t [s]: the controller (with its own gravity
    model), the reference (q_d, q_d', q_d'') as (N, n) arrays and the feed-forward torque (N, n) or None."""

    controller: PdController
    t: np.ndarray
    reference: tuple[np.ndarray, np.ndarray, np.ndarray]
    feedforward: np.ndarray | None = None


def simulate_loop(arm: ArmModel, loop: ClosedLoop, q0: np.ndarray) -> np.ndarray:
    """q (N, n) of `arm` under `loop`, noise-free (irb_ident.simulated_run.track, the loop irb-excite runs), from q0
    with the reference's initial speed."""
    sim = PlantSimulator(ArmPlant(arm), float(loop.t[1] - loop.t[0]), arm.limits['effort'], None, 0, q0,
                         loop.reference[1][0])
    return track(sim, loop.t, loop.reference, loop.controller, loop.feedforward).q


def instrumental(data: Regression, signals: ArmSignals, loop: ClosedLoop, options: ProcessingOptions,
                 twin: Estimate | None = None) -> Estimate:
    """theta_iv of the module docstring for the regression `data` built from `signals` with `options` (the
    training part); `twin` is the consistent estimate whose arm the simulation uses (fitted when None)."""
    twin = twin or consistent(data)
    standard = data.base.standard
    arm = standard.arm_with(twin.standard)
    if len(loop.t) != len(signals):
        raise InputError(f'the loop has {len(loop.t)} samples, the record {len(signals)}')
    q_sim = simulate_loop(arm, loop, signals.q[0])
    simulated = ArmSignals(q_sim, signals.tau, signals.rate, signals.joint_names)
    same = ProcessingOptions(cutoff_hz=data.cutoff, rate_hz=data.rate, rest_speed=options.rest_speed, lag_s=data.lag,
                             order=options.order, parallel_ratio=options.parallel_ratio, drop_resting=False,
                             velocity='differentiated')  # the twin's simulation logs no velocity: alike for both
    instruments = regression(simulated, data.base, same)
    measured = regression(signals, data.base, same)
    rows = ~measured.resting  # the rows the fit used
    if len(instruments.y) != len(measured.y):
        raise InputError('the simulated twin and the record gave different rows')
    z, w, y = instruments.w[rows], measured.w[rows], measured.y[rows]
    scale = np.where(np.linalg.norm(w, axis=0) > 0, np.linalg.norm(w, axis=0), 1.0)
    zw = (z / scale).T @ (w / scale)
    theta = np.linalg.solve(zw, (z / scale).T @ y) / scale
    residual = y - w @ theta
    variance = float(residual @ residual) / max(len(y) - len(theta), 1)
    inverse = np.linalg.inv(zw)
    zz = (z / scale).T @ (z / scale)
    covariance = variance * (inverse @ zz @ inverse.T) / np.outer(scale, scale)
    joints = measured.joint[rows]
    sigma = np.array([np.sqrt(np.mean(residual[joints == j] ** 2)) for j in range(standard.n)])
    return Estimate('iv', theta, covariance, sigma)


@dataclass(frozen=True)
class LoopSpec:
    """The closed loop an excitation bag was recorded under (irb-excite --trajectory): the trajectory file
    (None: BAG/excitation.yaml) and the PD + gravity of the robot's nominal model at `bandwidth` [Hz]."""

    trajectory: Path | None = None
    bandwidth: float = 5.0
    damping: float = 1.0
    feedforward: bool = False

    def closed_loop(self, arm: ArmModel, bag: Path, samples: int, rate: float, first: int = 0) -> ClosedLoop:
        """The loop on the grid of `samples` samples at `rate` from sample `first` of the bag."""
        path = self.trajectory or Path(bag) / 'excitation.yaml'
        if not path.is_file():
            raise InputError(f'--estimator iv needs the excitation that ran: no {path} (give --trajectory FILE)')
        trajectory = load_trajectory(path, arm, rate)
        t = (first + np.arange(samples)) / rate
        reference = trajectory.sample(t)
        feedforward = nominal_feedforward(arm, reference) if self.feedforward else None
        return ClosedLoop(PdController.from_bandwidth(arm, self.bandwidth, self.damping), t, reference, feedforward)
