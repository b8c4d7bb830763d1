"""The edge rule of zero-phase filtering (ROS-free), shared by the arm's signal processing and the torque merge.

A zero-phase Butterworth low-pass (filtered forwards and backwards) and the central differences of its output are
wrong near both ends of a record, where the filter starts from nothing: irb_ident.arm.processing drops those samples
before the regression, irb_bags.torque_merge before it correlates the model's torque with the torque log.
"""

from __future__ import annotations

EDGE_CYCLES = 4.0  # dropped at each end, per zero-phase filter: this many periods of its cut-off (a 4th-order
# Butterworth's impulse response has died out to < 1e-3 of its peak by then)
