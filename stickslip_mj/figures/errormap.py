"""Figures of measured error maps: |e| contours over a plane (Fig. 2), errors along x (Fig. 4).

Also the Fig. 2 panels of several drive strategies side by side (:func:`plot_strategies`).
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from stickslip_mj.figures import plots
from stickslip_mj.maps.errormap_result import ErrorMapResult
from stickslip_mj.maps.whole_space import PATTERNS, FavouredSet
from stickslip_mj.physics.drive import AXIS_ORDER, Axis


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    fig = Figure(figsize=(5.5, 4.5), layout="constrained")
    return fig.add_subplot()


def _unit(axis: Axis) -> tuple[float, str]:
    return (1.0, "rad/s") if axis is Axis.THETA else (1e3, "mm/s")


def plot_error_contours(result: ErrorMapResult, *, ax: Axes | None = None,
                        levels: int | np.ndarray = 10, plane_only: bool = True) -> dict:
    """Contour lines of |e| (mm/s; rotation as the foot speed at L) over the requested plane.

    Args:
        result: a measured error map.
        ax: axes to draw on (default a new Figure's).
        levels: number of contour levels or their values, mm/s.
        plane_only: the error in the plane of the request (Fig. 2: for xy, |(e_x, e_y)|), or
            all three components.

    Returns:
        {'contour': QuadContourSet, 'labels': list of Text, 'ax': Axes}.
    """
    ax = _axes(ax)
    a, b = result.axes
    (fa, ua), (fb, ub) = _unit(a), _unit(b)
    norm = result.error_norm(plane_only=plane_only) * 1e3
    cs = ax.contour(result.grid_a * fa, result.grid_b * fb, norm.T, levels=levels,
                    cmap="viridis")
    labels = ax.clabel(cs, fmt="%.2g", fontsize=7)
    ax.set_xlabel(f"requested u_{a.value} ({ua})")
    ax.set_ylabel(f"requested u_{b.value} ({ub})")
    which = f"(e_{a.value}, e_{b.value})" if plane_only else "e"
    ax.set_title(f"|{which}| (mm/s, theta at L = {result.length_scale * 1e3:g} mm), "
                 f"{result.provenance.get('preset', '')}", fontsize=9)
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    return dict(contour=cs, labels=labels, ax=ax)


def plot_axis_errors(result: ErrorMapResult, *, axis: Axis = Axis.X, ax: Axes | None = None,
                     ratio: float = 0.3) -> dict:
    """Error components against u_axis when actuating along ``axis`` alone, with +-ratio*|u|.

    Args:
        result: a measured error map (its favoured-direction sweep is used).
        axis: the actuated axis.
        ax: axes to draw on (default a new Figure's).
        ratio: slope of the bound lines (the paper's 0.3).

    Returns:
        {'errors': list of Line2D (e_x, e_y, L*e_theta), 'bounds': list of Line2D, 'ax': Axes}.
    """
    ax = _axes(ax)
    j = AXIS_ORDER.index(axis)
    req, err = result.axis_requested, result.axis_error
    on = (req[:, j] != 0) & (np.count_nonzero(req, axis=1) == 1)
    order = np.argsort(req[on, j])
    u = req[on, j][order]
    e = err[on][order] * np.array([1.0, 1.0, result.length_scale])
    fu, uu = _unit(axis)
    lines = []
    for i, name in enumerate(("e_x", "e_y", "L e_theta")):
        (ln,) = ax.plot(u * fu, e[:, i] * 1e3, marker="o", ms=3, label=name)
        lines.append(ln)
    span = np.array([u.min(), 0.0, u.max()])
    scale = 1.0 if axis is not Axis.THETA else result.length_scale
    bounds = [ax.plot(span * fu, s * ratio * np.abs(span) * scale * 1e3, "k--", lw=0.8,
                      label=f"+-{ratio:g} |u_{axis.value}|" if s > 0 else None)[0]
              for s in (1, -1)]
    ax.set_xlabel(f"requested u_{axis.value} ({uu})")
    ax.set_ylabel("velocity error (mm/s)")
    ax.set_title(f"error when actuating in {axis.value}, {result.provenance.get('preset', '')}")
    ax.legend(fontsize=8)
    return dict(errors=lines, bounds=bounds, ax=ax)


def save_figure(fig: Figure, path: str | os.PathLike) -> pathlib.Path:
    """Write a figure through a temporary file in the same folder and a rename."""
    return plots.save_figure(fig, path, dpi=120)


def plot_strategies(rows: Sequence[Sequence[ErrorMapResult]], *, fig: Figure | None = None,
                    levels: int = 10) -> dict:
    """Fig. 2 panels side by side: one row per plane, one column per drive strategy.

    Each row shares its contour levels (0 to the row's largest |e|), so that the strategies of
    one plane compare by eye; each panel's title names its drive
    (:attr:`ErrorMapResult.drive`).

    Args:
        rows: error maps, rows[i][k] the plane i's map under strategy k (same grid per row).
        fig: figure to draw on (default a new one, 4.2 x 3.6 inches per panel).
        levels: contour levels per row.

    Returns:
        {'fig': Figure, 'axes': (nrow, ncol) array of Axes, 'contours': list of lists of
        QuadContourSet}.
    """
    nrow, ncol = len(rows), max(len(r) for r in rows)
    if fig is None:
        fig = Figure(figsize=(4.2 * ncol, 3.6 * nrow), layout="constrained")
    axes = np.atleast_2d(np.asarray(fig.subplots(nrow, ncol, squeeze=False)))
    contours = []
    for i, row in enumerate(rows):
        top = max(float(np.max(r.error_norm(plane_only=True))) for r in row) * 1e3
        lv = np.linspace(0.0, top, levels + 1)[1:]
        cs_row = []
        for k, res in enumerate(row):
            out = plot_error_contours(res, ax=axes[i, k], levels=lv)
            axes[i, k].set_title(f"{res.drive}: |e| in the {res.plane} plane (mm/s), "
                                 f"{res.provenance.get('preset', '')}", fontsize=9)
            cs_row.append(out["contour"])
        contours.append(cs_row)
    return dict(fig=fig, axes=axes, contours=contours)


def _pattern_label(p: np.ndarray) -> str:
    names = ("x", "y", "th")
    return " ".join(("+" if v > 0 else "-") + n for v, n in zip(p, names, strict=True) if v)


def plot_favoured_set(fs: FavouredSet, *, ax: Axes | None = None) -> dict:
    """c_k of the 26 directions at each share of the box corner, the favoured ones marked.

    A cell is the direction's (1 + margin) running-maximum error ratio at that share; the first
    share at or above the threshold shows at the colour scale's top, the shares past it blank
    (not favoured there). The directions are
    labelled by their signs (``+x -th``: u_x > 0, u_theta < 0).

    Returns:
        ``{"image": AxesImage, "colorbar": Colorbar}``.
    """
    ax = _axes(ax)
    data = np.ma.masked_invalid(fs.all_c.T)
    im = ax.imshow(data, aspect="auto", cmap="viridis", vmin=0.0, vmax=fs.threshold,
                   origin="lower")
    ax.set_yticks(range(len(fs.shares)), [f"{s:g}" for s in fs.shares])
    ax.set_xticks(range(len(PATTERNS)), [_pattern_label(p) for p in PATTERNS], rotation=90,
                  fontsize="small")
    ax.set_ylabel("share of the box corner")
    ax.set_title(f"c_k along the 26 directions (favoured below {fs.threshold:g}; "
                 f"{len(fs.vectors)} favoured, kappa {fs.kappa:.3f})")
    cb = ax.figure.colorbar(im, ax=ax, label="c_k")
    return {"image": im, "colorbar": cb}
