"""Figures of physics runs (open-loop paths, laws).

Each takes result data and an optional Axes and returns the artists it drew. Nothing here calls
pyplot or changes global state.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from stickslip_mj.core.files import atomic_path
from stickslip_mj.physics.trajectory import Trajectory


def new_axes(ax: Axes | None, **subplot_kw) -> Axes:
    """``ax`` or the single Axes of a new Figure (not registered with pyplot)."""
    if ax is not None:
        return ax
    fig = Figure(figsize=(6.0, 4.5), layout="constrained")
    return fig.add_subplot(**subplot_kw)


def plot_paths(trajs: Mapping[str, Trajectory], ax: Axes | None = None) -> list:
    """Platform paths in the plane, mm, one line per labelled trajectory."""
    ax = new_axes(ax)
    artists = []
    for label, tr in trajs.items():
        (line,) = ax.plot(tr.pose[:, 0] * 1e3, tr.pose[:, 1] * 1e3, label=label)
        artists.append(line)
        artists.append(ax.plot(tr.pose[-1, 0] * 1e3, tr.pose[-1, 1] * 1e3, "o",
                               color=line.get_color(), ms=3)[0])
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return artists


def plot_heading(trajs: Mapping[str, Trajectory], ax: Axes | None = None) -> list:
    """Heading against time, one line per labelled trajectory."""
    ax = new_axes(ax)
    artists = [ax.plot(tr.t, np.degrees(tr.pose[:, 2]), label=label)[0]
               for label, tr in trajs.items()]
    ax.set_xlabel("t [s]")
    ax.set_ylabel("theta [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return artists


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 130) -> pathlib.Path:
    """Write a figure through a temporary file and a rename."""
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return path


def axes_figure(trajs: Mapping[str, Trajectory], rot: Sequence[str]) -> Figure:
    """The open-loop demo figure: paths of the translation drives, heading of the rotation ones."""
    fig = Figure(figsize=(11.0, 4.5), layout="constrained")
    a, b = fig.subplots(1, 2)
    plot_paths({k: v for k, v in trajs.items() if k not in rot}, ax=a)
    a.set_title("open-loop drive along +-x, +-y (150 V)")
    plot_heading({k: v for k, v in trajs.items() if k in rot}, ax=b)
    b.set_title("open-loop drive along +-theta (150 V)")
    return fig
