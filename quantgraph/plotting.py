"""Matplotlib figures from results: paper-style mean ± σ bands over seeds.

``plot_closed_loops`` draws, for each labelled batch of trajectories
(e.g. ``{"LS": local, "GS": global}``), the mean over seeds of every state
component and of the input, with a ±σ band (paper Figs. 3 and 4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._io import atomic_path


def plot_closed_loops(batches: dict, state_names, dt: float, path, title: str = "",
                      input_name: str = "u") -> Path:
    """Write a figure of mean ± σ bands; ``batches`` maps a label to ``(xs, us)``
    with ``xs`` ``(seeds, T+1, n_x)`` and ``us`` ``(seeds, T, n_u)``.  Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(state_names) + [input_name]
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True)
    for label, (xs, us) in batches.items():
        xs, us = np.asarray(xs), np.asarray(us)
        held = np.concatenate([us[:, :, 0], us[:, -1:, 0]], axis=1)  # the last input spans to T
        series = [xs[:, :, i] for i in range(xs.shape[2])] + [held]
        for ax, values, name in zip(axes, series, names):
            time = dt * np.arange(values.shape[1])
            mean, std = values.mean(axis=0), values.std(axis=0)
            drawstyle = "steps-post" if name == input_name else "default"
            (line,) = ax.plot(time, mean, label=label, drawstyle=drawstyle)
            ax.fill_between(time, mean - std, mean + std, alpha=0.25, color=line.get_color(),
                            step="post" if name == input_name else None)
            ax.set_ylabel(name)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return Path(path)
