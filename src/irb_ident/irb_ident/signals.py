"""Signal tools both identification methods use (ROS-free): the zero-phase low-pass, spectra, the cut-off rule,
and the residual's autocorrelation (variance inflation, whiteness).

The cut-off rule (motion_cutoff): `factor` x the bandwidth of the motion, the frequency below which `share`
(99 %) of the signal's power lies (mean removed), at most 0.4 x the sampling rate. The whole arm low-passes q at
CUTOFF_FACTOR = 20 x the bandwidth of q (Hann-windowed against leakage; irb_ident.arm.processing): the
position's spectrum, because differentiated sensor noise is white and would push a velocity's bandwidth to the
Nyquist rate. Joint 6 suggests a low-pass of SUGGESTED_FACTOR = 10 x the bandwidth of q dot (thesis §2.8), with
which its verification differentiates q dot (irb_ident.thesis.identify; the SVF regression itself needs none).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

__all__ = ['CUTOFF_FACTOR', 'SUGGESTED_FACTOR', 'autocorrelation', 'lowpass', 'motion_cutoff', 'power_spectrum',
           'residual_whiteness', 'variance_inflation']

CUTOFF_FACTOR = 20.0  # the arm's q cut-off / the bandwidth of q
SUGGESTED_FACTOR = 10.0  # joint 6's suggested low-pass / the bandwidth of q dot
MAX_CUTOFF_SHARE = 0.4  # a cut-off is at most this share of the sampling rate


def lowpass(x: np.ndarray, cutoff: float, rate: float, order: int = 4) -> np.ndarray:
    """Butterworth low-pass of order `order` at `cutoff` [Hz], applied forward and backward along axis 0 (zero
    phase: no lag, the magnitude response squared); `rate` [Hz] is the sampling rate."""
    sos = scipy.signal.butter(order, cutoff, fs=rate, output='sos')
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def power_spectrum(x: np.ndarray, dt: float, window: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum |X(f)|^2 / N of the mean-removed signal x (N,) sampled every `dt` [s] (thesis
    §2.9), Hann-windowed against leakage with `window`; frequencies in Hz."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    if window:
        x = x * np.hanning(len(x))
    return np.fft.rfftfreq(len(x), dt), np.abs(np.fft.rfft(x)) ** 2 / len(x)


def motion_cutoff(x: np.ndarray, dt: float, factor: float, share: float = 0.99, window: bool = False) -> float:
    """The cut-off rule of the module docstring [Hz]: `factor` x the largest bandwidth over the columns of x (N,)
    or (N, n), a bandwidth being the frequency below which `share` of a column's power lies (power_spectrum),
    at most 0.4 / dt; 0.4 / dt when no column moves."""
    columns = np.asarray(x, dtype=float).reshape(len(x), -1).T
    best = 0.0
    for column in columns:
        freqs, power = power_spectrum(column, dt, window)
        total = float(np.sum(power[1:]))
        if len(freqs) < 2 or total <= 0.0:
            continue
        cumulative = np.cumsum(power[1:]) / total
        best = max(best, float(freqs[1:][min(np.searchsorted(cumulative, share), len(cumulative) - 1)]))
    highest = MAX_CUTOFF_SHARE / dt
    return min(factor * best, highest) if best > 0 else highest


def autocorrelation(residual: np.ndarray, lags: int) -> np.ndarray | None:
    """The normalised autocorrelations rho_1..rho_lags of the mean-removed residual; None when it is constant."""
    e = residual - residual.mean()
    denominator = float(e @ e)
    if denominator == 0.0:
        return None
    return np.array([e[:-k] @ e[k:] / denominator for k in range(1, lags + 1)])


def variance_inflation(residual: np.ndarray, lags: int) -> float:
    """1 + 2 sum_k (1 - k/(L+1)) rho_k over k = 1..L: how much a coloured residual inflates the variance of LS
    estimates over the white-noise formula (Bartlett window over the filter's memory). A filtered regression (the
    SVF, the arm's parallel decimation) colours the equation error, so sigma^2 (Phi^T Phi)^-1 alone understates
    the spread of theta by far."""
    rho = autocorrelation(residual, lags) if lags >= 1 else None
    if rho is None:
        return 1.0
    weights = 1.0 - np.arange(1, lags + 1) / (lags + 1)
    return max(1.0, float(1.0 + 2.0 * np.sum(weights * rho)))


def residual_whiteness(residual: np.ndarray, lags: int = 20) -> float:
    """Share of normalised autocorrelations at lags 1..`lags` inside the 95 % band +-1.96/sqrt(N); a white
    residual gives about 0.95."""
    rho = autocorrelation(residual, lags)
    if rho is None:
        return 1.0
    return float(np.mean(np.abs(rho) <= 1.96 / math.sqrt(len(residual))))
