"""Human-readable output of a whole-arm identification: the one-line headline, the torque plots and summary.md."""

from __future__ import annotations

from pathlib import Path

from irb_ident.arm.identify import ArmIdentification

__all__ = ['headline', 'write_arm_report']


def headline(result: ArmIdentification) -> str:
    """One line: robot, base parameters, estimator, samples, condition, torque lag, cut-off."""
    return (f'{result.arm.name}: {result.base.count} base parameters, estimator {result.estimate.estimator}, '
            f'{result.n_samples} samples; cond {result.condition:.3g} (normalised; raw '
            f'{result.condition_unscaled:.3g}); torque lag {1e3 * result.train.lag:.2f} ms; cut-off '
            f'{result.train.cutoff:.3g} Hz')


def write_arm_report(result: ArmIdentification, folder: Path, title: str) -> list[Path]:
    """Measured against predicted torque and the residual per joint (held-out rows when there are any), and
    summary.md with the tables; returns the files written."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    data = result.validation if result.validation is not None else result.train
    which = 'held out' if result.validation is not None else 'training'
    predicted = data.w @ result.estimate.theta
    joints = result.train_metrics.joints
    figure, axes = plt.subplots(len(joints), 2, figsize=(12, 2.0 * len(joints)), sharex=True, squeeze=False)
    metrics = result.validation_metrics or result.train_metrics
    for j, name in enumerate(joints):
        rows = data.joint == j
        axes[j, 0].plot(data.t[rows], data.y[rows], lw=0.8, label='measured')
        axes[j, 0].plot(data.t[rows], predicted[rows], lw=0.8, label='predicted')
        axes[j, 0].set_ylabel(f'{name} [N m]')
        axes[j, 1].plot(data.t[rows], data.y[rows] - predicted[rows], lw=0.6, color='tab:red')
        axes[j, 1].set_ylabel('residual [N m]')
        axes[j, 1].set_title(f'RMSE {metrics.rmse[j]:.3g} N m ({100 * metrics.rel_rmse[j]:.1f} %)', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(f'{title}: {which} torque, {result.estimate.estimator}', fontsize=9)
    axes[-1, 0].set_xlabel('t [s]')
    axes[-1, 1].set_xlabel('t [s]')
    figure.tight_layout()
    plot = folder / 'torque_prediction.png'
    figure.savefig(plot, dpi=110)
    plt.close(figure)
    summary = folder / 'summary.md'
    lines = [f'# {title}', '', f'estimator {result.estimate.estimator}; {result.base.count} base parameters of '
             f'{result.base.standard.p}; cond {result.condition:.3g} (normalised columns; raw '
             f'{result.condition_unscaled:.3g}); lag {1e3 * result.train.lag:.2f} ms; cut-off '
             f'{result.train.cutoff:.3g} Hz', '', '## Torque RMSE (relative: RMSE / RMS of the measured torque)', '',
             result.metrics_table(), '', '## Base parameters', '', '| # | value | std | rel. std | combines |',
             '|---|---|---|---|---|']
    for k, row in enumerate(result.base_table()):
        lines.append(f'| {k} | {row["value"]:.5g} | {row["std"]:.2g} | {100 * row["rel_std"]:.1f} % | '
                     f'{row["combines"]} |')
    if result.warnings:
        lines += ['', '## Warnings', ''] + [f'- {w}' for w in result.warnings]
    summary.write_text('\n'.join(lines) + '\n')
    return [plot, summary]
