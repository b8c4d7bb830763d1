"""Human-readable output of a joint-6 identification: the summary table, PNG plots like the thesis figures,
Markdown."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from irb_ident.signals import power_spectrum
from irb_ident.thesis.identify import Identification
from irb_model.joint6 import Joint6Plant
from irb_model.params import PARAMETER_NAMES, Joint6Params

UNITS = {'k1': 'rad/s^2', 'k2': '1/s', 'k3': '1/m', 'k4': '1/m', 'ku': 'rad/(N m s^2)'}


def summary_table(result: Identification, reference: Joint6Params | None = None) -> str:
    """The estimates side by side with their standard deviations, then the quality figures and warnings."""
    header = f'{"parameter":<10}{"theta1 (LS)":>14}{"std":>11}{"theta2 (IV)":>14}{"bounded LS":>14}'
    if reference is not None:
        header += f'{"reference":>12}'
    lines = [header, '-' * len(header)]
    for name in PARAMETER_NAMES:
        row = f'{name:<10}{getattr(result.theta1, name):>14.5g}{result.std[name]:>11.2g}'
        row += f'{getattr(result.theta2, name):>14.5g}' if result.theta2 else f'{"-":>14}'
        row += f'{getattr(result.theta_bounded, name):>14.5g}' if result.theta_bounded else f'{"-":>14}'
        if reference is not None:
            row += f'{getattr(reference, name):>12.5g}'
        lines.append(f'{row}   [{UNITS[name]}]')
    verdict = 'yes' if result.persistently_exciting else 'NO'
    lines += [
        '',
        f'samples used            {result.n_samples} (lambda = {result.lam:g} rad/s)',
        f'sigma^2 (eq. 3.19)      {result.sigma2:.4g}' + (
            f'   theta2: {result.sigma2_theta2:.4g}' if result.sigma2_theta2 is not None else ''),
        f'regressor condition     {result.condition:.4g} (column-normalised; raw {result.condition_raw:.3g})',
        f'persistently exciting   {verdict}',
        f'verification fit        {result.fit_percent:.2f} % (theta1)' + (
            f', {result.fit_percent_theta2:.2f} % (theta2)' if result.fit_percent_theta2 is not None else ''),
        f'residual whiteness      {result.whiteness:.0%} of autocorrelations inside the 95 % band',
        f'suggested low-pass      {result.cutoff_hz:.3g} Hz (power spectrum of q dot)',
    ]
    if result.warnings:
        lines += ['', 'warnings:'] + [f'  - {w}' for w in result.warnings]
    return '\n'.join(lines)


def write_report(result: Identification, folder: Path, title: str) -> list[Path]:
    """PNGs like thesis figures 3.9-3.14 plus the spectrum, and summary.md; returns the files written."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    signals = result.signals
    assert signals is not None
    written = []

    def save(fig, name: str) -> None:
        path = folder / name
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)

    fig, axes = plt.subplots(3, 1, figsize=(9, 7))
    for ax, (label, x) in zip(axes, (('q [rad]', signals.q), ('q dot [rad/s]', signals.qd), ('u [N m]', signals.u)),
                              strict=True):
        freqs, power = power_spectrum(x, signals.dt)
        ax.semilogy(freqs[1:], power[1:] + 1e-300, lw=0.8)
        ax.axvline(result.cutoff_hz, color='r', ls='--', lw=0.8, label=f'suggested cutoff {result.cutoff_hz:.2g} Hz')
        ax.set_ylabel(f'power of {label}')
        ax.set_xlim(0, min(freqs[-1], 5 * result.cutoff_hz))
    axes[0].legend()
    axes[-1].set_xlabel('frequency [Hz]')
    fig.suptitle(f'{title}: power spectra (thesis §2.9)')
    save(fig, 'spectrum.png')

    for label, verification in (('theta1', result.verification), ('theta2', result.verification_theta2)):
        if verification is None:
            continue
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for ax, (name, error) in zip(axes, (('q - q_sim [rad]', verification.q_error),
                                            ('q dot - q_sim dot [rad/s]', verification.qd_error),
                                            ('q ddot - q_sim ddot [rad/s^2]', verification.qdd_error)), strict=True):
            ax.plot(signals.t, error, lw=0.8)
            ax.set_ylabel(name)
        axes[-1].set_xlabel('t [s]')
        fig.suptitle(f'{title}: verification simulation with {label} (fit {verification.fit_percent:.1f} %), '
                     'cf. thesis fig. 3.9-3.12')
        save(fig, f'verification_{label}.png')

    velocity = np.linspace(-np.max(np.abs(signals.qd)), np.max(np.abs(signals.qd)), 801)
    angle = np.linspace(np.min(signals.q), np.max(signals.q), 400)
    fig, (friction_ax, gravity_ax) = plt.subplots(1, 2, figsize=(11, 4.5))
    for label, theta in (('theta1', result.theta1), ('theta2', result.theta2), ('bounded', result.theta_bounded)):
        if theta is None:
            continue
        plant = Joint6Plant(theta)
        friction_ax.plot(velocity, [plant.friction(v) / theta.ku for v in velocity], label=label)
        gravity_ax.plot(angle, [plant.gravity(a) / theta.ku for a in angle], label=label)
    friction_ax.set_xlabel('q dot [rad/s]')
    friction_ax.set_ylabel('friction torque (k1 sign + k2 q dot)/ku [N m]')
    gravity_ax.set_xlabel('q [rad]')
    gravity_ax.set_ylabel('gravity torque (k3 g sin + k4 g cos)/ku [N m]')
    friction_ax.legend()
    fig.suptitle(f'{title}: friction and gravity models (cf. thesis fig. 3.13-3.14)')
    save(fig, 'friction_gravity.png')

    summary = folder / 'summary.md'
    images = '\n'.join(f'![{p.stem}]({p.name})' for p in written)
    summary.write_text(f'# {title}\n\n```\n{summary_table(result)}\n```\n\n{images}\n')
    written.append(summary)
    return written

