"""PNG figures of the game experiments (matplotlib, headless Agg backend)."""

from __future__ import annotations

import os
from typing import Sequence

from astop_policy.core.experiments import Curves
import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLOURS = {'SP': '#d95f02', 'OP': '#7570b3', 'ASTOP': '#1b9e77', 'VSOP': '#e7298a',
           'RANDOM': '#666666'}


def plot_curves(curves: Curves, path: str | os.PathLike[str], title: str) -> None:
    """
    Figures 4 and 6: training and cross-play reward against training iterations.

    Lines are means over seeds, bands one standard deviation over seeds; the dashed line is
    the game's label-free optimum.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    x = curves.iterations
    for ax, data, label in ((axes[0], curves.training, "training (each learner's own objective)"),
                            (axes[1], curves.cross, 'zero-shot cross-play')):
        for algorithm, values in data.items():
            mean, std = values.mean(axis=0), values.std(axis=0)
            colour = COLOURS.get(algorithm)
            ax.plot(x, mean, label=algorithm, color=colour)
            ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)
        ax.axhline(curves.ceiling.normalised, color='black', linestyle='--', linewidth=0.8,
                   label='label-free optimum' if ax is axes[1] else None)
        ax.set_xscale('log')
        ax.set_xlabel('training iterations (joint-action samples)')
        ax.set_title(label)
        ax.grid(alpha=0.3)
    seeds = next(iter(curves.training.values())).shape[0]
    axes[0].set_ylabel('normalised reward (1.0 = best joint action)')
    axes[1].legend(loc='center right', fontsize='small')
    fig.suptitle(f'{title}: mean over {seeds} seeds, band = 1 sd')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_matrix(values: np.ndarray, labels: Sequence[str], path: str | os.PathLike[str],
                title: str) -> None:
    """Figure 7: a cross-play matrix (rows: seat-0 policy, columns: seat-1 policy)."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    image = ax.imshow(values, cmap='viridis', vmin=min(0.0, float(values.min())), vmax=1.0,
                      interpolation='nearest')
    ax.set_xlabel('policy in seat 1 (robot two)')
    ax.set_ylabel('policy in seat 0 (robot one)')
    groups: list[tuple[str, int, int]] = []
    for i, label in enumerate(labels):
        if groups and groups[-1][0] == label:
            groups[-1] = (label, groups[-1][1], i)
        else:
            groups.append((label, i, i))
    ticks = [(a + b) / 2 for _, a, b in groups]
    ax.set_xticks(ticks, [g[0] for g in groups])
    ax.set_yticks(ticks, [g[0] for g in groups])
    for _, a, b in groups[1:]:
        ax.axhline(a - 0.5, color='white', linewidth=1)
        ax.axvline(a - 0.5, color='white', linewidth=1)
    fig.colorbar(image, ax=ax, label='normalised joint reward')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
