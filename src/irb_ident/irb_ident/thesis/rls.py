"""Online identification: the state-variable-filtered regression of eq. 3.12-3.17 sample by sample, solved by
recursive least squares with a forgetting factor (Söderström and Stoica ch. 9)."""

from __future__ import annotations

import math

import numpy as np

from irb_ident.thesis.identify import svf_coefficients
from irb_model.errors import InputError
from irb_model.params import PARAMETER_NAMES, STANDARD_GRAVITY, Joint6Params


class _Filter:
    """One discrete filter (b, a) applied sample by sample (direct form II transposed, order 2)."""

    def __init__(self, b: np.ndarray, a: np.ndarray) -> None:
        self.b = [float(x) / float(a[0]) for x in b]
        self.a = [float(x) / float(a[0]) for x in a]
        while len(self.b) < 3:
            self.b.insert(0, 0.0)
        self.z1 = self.z2 = 0.0

    def __call__(self, x: float) -> float:
        b0, b1, b2 = self.b
        _, a1, a2 = self.a
        y = b0 * x + self.z1
        self.z1 = b1 * x - a1 * y + self.z2
        self.z2 = b2 * x - a2 * y
        return y


class OnlineJoint6Identifier:
    """theta of eq. 3.11 updated on every sample (q, q', u), u being the torque acting after the sample.

    forgetting = 1 gives the batch least-squares estimate (up to the prior `initial_covariance`); below 1 the
    memory is about 1/(1 - forgetting) samples. The first `transient` samples only run the filters.
    """

    def __init__(self, dt: float, lam: float = 20.0, forgetting: float = 1.0, initial_covariance: float = 1e6,
                 transient: int | None = None, g: float = STANDARD_GRAVITY) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise InputError(f'forgetting factor must be in (0, 1], got {forgetting!r}')
        self.dt, self.lam, self.forgetting, self.g = dt, lam, forgetting, g
        self.initial_covariance = initial_covariance
        self.transient = round(20.0 / lam / dt) if transient is None else transient
        self.reset()

    def restart_filters(self) -> None:
        """After a gap in the samples: restart the filters (and their start-up transient), keep theta and P."""
        theta, covariance = self.theta, self.covariance
        self.reset()
        self.theta, self.covariance = theta, covariance

    def reset(self) -> None:
        lam, dt = self.lam, self.dt
        foh, zoh = svf_coefficients(lam, dt, False, 'foh'), svf_coefficients(lam, dt, False, 'zoh')
        self._y = _Filter(*svf_coefficients(lam, dt, True, 'foh'))
        self._columns = [_Filter(*foh), _Filter(*foh), _Filter(*foh), _Filter(*foh), _Filter(*zoh)]
        self.theta = np.zeros(len(PARAMETER_NAMES))
        self.covariance = np.eye(len(PARAMETER_NAMES)) * self.initial_covariance
        self.samples = 0

    def update(self, q: float, qd: float, u: float) -> None:
        """Feed one sample (same convention as identify.JointSignals)."""
        if not (math.isfinite(q) and math.isfinite(qd) and math.isfinite(u)):
            raise InputError('non-finite sample')
        y = self._y(q)
        sign = 1.0 if qd > 0 else (-1.0 if qd < 0 else 0.0)
        raw = (-sign, -qd, -self.g * math.sin(q), -self.g * math.cos(q), u)
        phi = np.array([f(x) for f, x in zip(self._columns, raw, strict=True)])
        self.samples += 1
        if self.samples <= self.transient:
            return
        p_phi = self.covariance @ phi
        gain = p_phi / (self.forgetting + phi @ p_phi)
        theta = self.theta + gain * (y - phi @ self.theta)
        covariance = (self.covariance - np.outer(gain, p_phi)) / self.forgetting
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(covariance))):
            raise InputError('the recursive estimate became non-finite; reset it')
        # Without excitation (joint at rest) forgetting < 1 makes P grow like forgetting^-t: cap it at the prior.
        if np.trace(covariance) > self.initial_covariance * len(theta):
            covariance *= self.initial_covariance * len(theta) / np.trace(covariance)
        self.theta, self.covariance = theta, covariance

    @property
    def estimate(self) -> Joint6Params:
        return Joint6Params(*(float(x) for x in self.theta), g=self.g)

    @property
    def covariance_trace(self) -> float:
        return float(np.trace(self.covariance))
