"""Figures of irb-experiments, laid out like thesis figures 4.1-4.11 (tracking error per scenario and omega)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from irb_control.experiments import AMPLITUDE, BROOM_LOSS_OMEGA, OMEGAS, TRANSIENT, CaseResult, index_results


def _curve(result: CaseResult, runs: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t, q, q_d, slip of one case's simulator log."""
    with np.load(runs / f'{result.case.name}.npz') as data:
        t, q, slip = data['t'], data['q'], data['slip']
    return t, q, AMPLITUDE * np.sin(result.effective_omega * t), slip


def plot_all(results: list[CaseResult], runs: Path, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    found = index_results(results)

    def pick(scenario: str, omega: float, controller: str = 'pbrc', limited: bool = False) -> CaseResult | None:
        return found.get((scenario, omega, controller, 'identified', limited, False))

    written: list[Path] = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)

    first = pick('e', OMEGAS[0])
    if first is not None:  # fig. 4.1: position and reference, empty gripper, omega = 0.1
        t, q, q_d, _ = _curve(first, runs)
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(t, q_d, 'k--', lw=1.0, label='q_d')
        ax.plot(t, q, lw=0.8, label='q (true)')
        ax.set(xlabel='simulated time [s]', ylabel='q6 [rad]', title='e, w = 0.1 rad/s (cf. thesis fig. 4.1)')
        ax.legend()
        save(fig, 'fig4_01_position_e_w0.1.png')
    for number, omega in zip(('02', '04', '08', '10'), OMEGAS, strict=True):  # fig. 4.2, 4.4, 4.8, 4.10
        curves = [(s, pick(s, omega)) for s in 'emtb']
        curves = [(s, r) for s, r in curves if r is not None]
        if not curves:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
        for scenario, result in curves:
            t, q, q_d, _ = _curve(result, runs)
            lost = f', lost at {result.lost_at:.0f} s' if result.lost_at is not None else ''
            axes[0].plot(t, q - q_d, lw=0.8, label=f'{scenario}{lost}')
            baseline = pick(scenario, omega, 'pd')
            if baseline is not None:
                t, q, q_d, _ = _curve(baseline, runs)
                axes[1].plot(t, q - q_d, lw=0.8, label=scenario)
        axes[0].set(ylabel='q~ [rad]', title=f'PBRC, identified parameters, w = {omega:g} rad/s')
        axes[1].set(ylabel='q~ [rad]', xlabel='simulated time [s]', title='PD + gravity baseline (same gains)')
        for ax in axes:
            ax.axvline(TRANSIENT, color='k', ls=':', lw=0.8)
            ax.legend(loc='upper right')
        settled = [r.max_error for _, r in curves if r.lost_at is None]
        if settled:
            axes[0].set_ylim(-3 * max(settled), 3 * max(settled))
        save(fig, f'fig4_{number}_errors_w{omega:g}.png')
    for number, omega in (('03', OMEGAS[0]), ('05', OMEGAS[1])):  # fig. 4.3, 4.5: eNFC and el5k5
        variants = [(s, pick(s, omega)) for s in ('e', 'eNFC', 'el5k5')]
        variants = [(s, r) for s, r in variants if r is not None]
        if len(variants) < 2:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
        for scenario, result in variants:
            t, q, q_d, _ = _curve(result, runs)
            for ax in axes:
                ax.plot(t, q - q_d, lw=0.8, label=f'{scenario} (max {result.max_error:.1e} rad)')
        scale = 3 * variants[0][1].max_error
        axes[0].set(ylabel='q~ [rad]', title=f'e, eNFC, el5k5 at w = {omega:g} rad/s (zoomed on e)',
                    ylim=(-scale, scale))
        axes[1].set(xlabel='simulated time [s]', ylabel='q~ [rad]', title='full scale')
        for ax in axes:
            ax.axvline(TRANSIENT, color='k', ls=':', lw=0.8)
            ax.legend(loc='upper right')
        save(fig, f'fig4_{number}_variants_w{omega:g}.png')
    broom = [(label, pick('b', BROOM_LOSS_OMEGA, limited=limited)) for label, limited in
             (('unlimited', False), ('limited', True))]
    broom = [(label, r) for label, r in broom if r is not None]
    if broom:  # fig. 4.6 / 4.7: the broom at 0.8 rad/s
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for label, result in broom:
            t, q, q_d, slip = _curve(result, runs)
            lost = f', lost at {result.lost_at:.1f} s' if result.lost_at is not None else ', held'
            text = f'{label} (w_eff = {result.effective_omega:.3f}{lost})'
            axes[0].plot(t, q - q_d, lw=0.8, label=text)
            axes[1].plot(t, 1e3 * slip, lw=0.8, label=text)
        axes[0].set(ylabel='q~ [rad]', title=f'broom, w = {BROOM_LOSS_OMEGA:g} rad/s (cf. thesis fig. 4.6-4.7)')
        axes[1].set(ylabel='slip in the grasp [mm]', xlabel='simulated time [s]')
        axes[1].axhline(300.0, color='r', ls=':', lw=0.8)
        for ax in axes:
            ax.legend(loc='upper left')
        save(fig, f'fig4_06_broom_w{BROOM_LOSS_OMEGA:g}.png')
    pairs = [(r, pick(r.case.scenario, r.case.omega, 'pd')) for r in results
             if r.case.controller == 'pbrc' and r.case.parameters == 'identified' and not r.case.limited]
    pairs = [(r, b) for r, b in pairs if b is not None]
    if pairs:  # PBRC against the baseline, every scenario
        fig, ax = plt.subplots(figsize=(10, 4))
        x = np.arange(len(pairs))
        ax.bar(x - 0.2, [r.max_error for r, _ in pairs], 0.4, label='PBRC (identified)')
        ax.bar(x + 0.2, [b.max_error for _, b in pairs], 0.4, label='PD + gravity')
        ax.set_xticks(x, [f'{r.case.scenario}\n{r.case.omega:g}' for r, _ in pairs])
        ax.set(yscale='log', ylabel='max |q~| after the transient [rad]', title='PBRC against the baseline')
        ax.legend()
        save(fig, 'summary_pbrc_vs_pd.png')
    return written
