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


def plot_drive(path: str | Path, samples, motor, title: str = "", max_points: int = 20000) -> Path:
    """Write a PNG of a FOC run: speed and reference, dq currents, dq voltages.

    ``samples`` is a :class:`~sensorless_speed.simulate.Samples` with the truth
    (theta, omega); dq components use the true rotor angle.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .frames import to_dq

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t = samples.t
    sl = slice(None, None, max(1, len(t) // max_points))
    theta_e = motor.n_p * samples.theta
    i_dq = to_dq(samples.i_ab, theta_e)
    # the published voltage acts over the period after its stamp; its angle is mid-period
    u_dq = to_dq(samples.v_ab, theta_e + 0.5 * motor.n_p * samples.omega * np.gradient(t))
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax = axes[0]
    ax.plot(t[sl], samples.omega[sl], "k-", lw=1.4, label=r"$\omega$")
    if samples.omega_ref is not None:
        ax.plot(t[sl], samples.omega_ref[sl], "C3--", lw=1.0, label=r"$\omega_{ref}$")
    ax.set_ylabel("speed [rad/s]")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    ax = axes[1]
    ax.plot(t[sl], i_dq[sl, 0], lw=0.8, label=r"$i_d$ (sampled)")
    ax.plot(t[sl], i_dq[sl, 1], lw=0.8, label=r"$i_q$ (sampled)")
    ax.set_ylabel("current [A]")
    ax.legend(fontsize=8)
    ax = axes[2]
    ax.plot(t[sl], u_dq[sl, 0], lw=0.8, label=r"$u_d$ (published)")
    ax.plot(t[sl], u_dq[sl, 1], lw=0.8, label=r"$u_q$ (published)")
    ax.plot(t[sl], np.hypot(samples.v_ab[sl, 0], samples.v_ab[sl, 1]), "k:", lw=0.8, label="|u|")
    ax.set_ylabel("voltage [V]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
