"""The torque-scale rule (ROS-free): how far one torque may scale against another and where it is judged.

Shared by the acceptance of an identified arm model (irb_ident.acceptance, check 4: the estimate's predicted torque
against the previous model's) and by `irb-bag merge-torque` (irb_bags.torque_merge: a logged torque against the
model's), so that a model error is told from a unit or side error by one band. Per joint, the least-squares gain
g = <m, l> / <m, m> of a torque l on a reference m (`scales`) must lie within 1/MAX_SCALE .. MAX_SCALE; a joint
whose reference torque RMS is below MODEL_SHARE of its effort limit is not judged (a URDF without friction
predicts next to nothing on a wrist: there is no scale to compare). The band's margins (model errors up to 2.6,
unit and side errors 10 or more) are given in irb_ident.acceptance.
"""

from __future__ import annotations

import numpy as np

MAX_SCALE = 4.0  # a joint's torque may scale against the reference by up to this factor (either way)
MODEL_SHARE = 0.02  # a reference torque RMS below this share of a joint's effort limit is not judged


def scales(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The least-squares gain g of `other` on `reference` along axis 0, <reference, other> / <reference,
    reference> per column (NaN where the reference is zero)."""
    reference, other = np.asarray(reference, float), np.asarray(other, float)
    energy = np.sum(reference**2, axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(energy > 0, np.sum(reference * other, axis=0) / np.where(energy > 0, energy, 1.0), np.nan)
