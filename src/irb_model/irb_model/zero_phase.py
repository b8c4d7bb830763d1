"""The edge rule of zero-phase filtering and the central differences of its output (ROS-free), shared by the arm's
signal processing, payload identification and the torque merge.

A zero-phase Butterworth low-pass (filtered forwards and backwards) and the central differences of its output are
wrong near both ends of a record, where the filter starts from nothing: irb_ident.arm.processing drops those samples
before the regression, irb_bags.torque_merge before it correlates the model's torque with the torque log.
"""

from __future__ import annotations

import numpy as np

EDGE_CYCLES = 4.0  # dropped at each end, per zero-phase filter: this many periods of its cut-off (a 4th-order
# Butterworth's impulse response has died out to < 1e-3 of its peak by then)


def central_differences(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(x', x'') of samples x (N, ...) at step dt by fourth-order central differences: x' = (x[k-2] - 8 x[k-1]
    + 8 x[k+1] - x[k+2]) / 12 dt, x'' = (-x[k-2] + 16 x[k-1] - 30 x[k] + 16 x[k+1] - x[k+2]) / 12 dt^2 (second-
    order np.gradient at the two samples of each end, which the filters' edges drop anyway). At a component of
    omega dt = 0.5 (20 Hz at 250 Hz) they err by 0.2 % and 0.1 %; the second-order first difference by 4 %, and
    it applied twice (x'' from the gradient of the gradient) by 8 %: a 250 Hz log's band to 20 Hz needs these."""
    x = np.asarray(x, dtype=float)
    first = np.gradient(x, dt, axis=0)
    second = np.gradient(first, dt, axis=0)
    if len(x) >= 5:
        first[2:-2] = (x[:-4] - 8.0 * x[1:-3] + 8.0 * x[3:-1] - x[4:]) / (12.0 * dt)
        second[2:-2] = (-x[:-4] + 16.0 * x[1:-3] - 30.0 * x[2:-2] + 16.0 * x[3:-1] - x[4:]) / (12.0 * dt * dt)
    return first, second
