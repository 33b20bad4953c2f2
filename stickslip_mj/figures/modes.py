"""Figures of the modal check (stickslip_mj.validation): the ring-downs with their fits."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from stickslip_mj.figures.plots import new_axes
from stickslip_mj.validation.ringdown import RingDown


def plot_ring_down(rd: RingDown, ax: Axes | None = None) -> list:
    """One ring-down against time (ms), over its fitted amplitude.

    The modal velocity, the fitted envelope, and the fit over the last five periods.
    """
    ax = new_axes(ax)
    t_ms = rd.t * 1e3
    scale = rd.amplitude
    sigma = rd.damping_ratio * 2 * np.pi * rd.frequency_hz
    env = np.exp(-sigma * rd.t)
    artists = [ax.plot(t_ms, (rd.signal - rd.offset) / scale, lw=0.4, color="C0",
                       label="MuJoCo, modal velocity")[0]]
    artists += ax.plot(t_ms, env, "--", color="C3", lw=1.0, label="fitted envelope")
    artists += ax.plot(t_ms, -env, "--", color="C3", lw=1.0)
    tail = rd.t >= rd.t[-1] - 5.0 / rd.frequency_hz
    artists += ax.plot(t_ms[tail], (rd.fitted(rd.t[tail]) - rd.offset) / scale, ":",
                       color="k", lw=0.8, label="fit")
    ax.set_title(f"{rd.name}: {rd.frequency_hz:.2f} Hz (lin. {rd.linearised_hz:.2f}), "
                 f"zeta {rd.damping_ratio:.2e}", fontsize="small")
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("v / A")
    ax.set_ylim(-1.15, 1.15)
    ax.grid(True, alpha=0.3)
    return artists


def ring_down_figure(rds: Sequence[RingDown]) -> Figure:
    """The ring-downs of several modes, two columns."""
    rows = (len(rds) + 1) // 2
    fig = Figure(figsize=(11.0, 2.6 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, 2)).ravel()
    for rd, ax in zip(rds, axes, strict=False):
        plot_ring_down(rd, ax=ax)
    for ax in axes[len(rds):]:
        ax.set_visible(False)
    axes[0].legend(fontsize="x-small", loc="lower left")
    return fig
