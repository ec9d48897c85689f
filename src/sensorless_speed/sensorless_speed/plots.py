"""Figures in the style of the paper's Figs. 1-3: speed, estimates, error."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_estimates(
    path: str | Path,
    t: np.ndarray,
    estimates: dict[str, np.ndarray],
    omega: np.ndarray | None = None,
    title: str = "",
    max_points: int = 20000,
) -> Path:
    """Write a PNG: omega and omega_hat per method (top), error per method (bottom).

    Long records are decimated to about ``max_points`` points for drawing.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    step = max(1, len(t) // max_points)
    sl = slice(None, None, step)
    rows = 2 if omega is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.6 * rows + 0.6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    if omega is not None:
        ax.plot(t[sl], omega[sl], "k-", lw=1.6, label=r"$\omega$ (true)")
    for name, w_hat in estimates.items():
        ax.plot(t[sl], w_hat[sl], lw=1.0, label=rf"$\hat\omega$ {name}")
    ax.set_ylabel("speed [rad/s]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    if omega is not None:
        ax = axes[1, 0]
        for name, w_hat in estimates.items():
            ax.plot(t[sl], (omega - w_hat)[sl], lw=1.0, label=name)
        ax.set_ylabel(r"$\omega-\hat\omega$ [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        finals = [np.abs((omega - w)[-len(t) // 10 :]).max() for w in estimates.values()]
        lim = 1.5 * max(max(finals), 1e-3)
        ax.set_ylim(-lim, lim)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
