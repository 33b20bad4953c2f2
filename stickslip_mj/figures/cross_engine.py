"""The cross-engine figure: MuJoCo against Drake and the exact reference (docs/cross_engine.md).

Drawn from :class:`stickslip_mj.validation.cross_engine.Comparison` and ``MapContrast`` objects;
nothing here imports Drake or calls pyplot.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from stickslip_mj.validation.cross_engine import Comparison, MapContrast

STYLE = {"mujoco": dict(color="C0", marker="o", label="MuJoCo"),
         "drake": dict(color="C3", marker="s", mfc="none", label="Drake")}


def cross_engine_figure(sweeps: Mapping[str, Comparison],
                        contrast: Mapping[str, MapContrast] | None = None) -> Figure:
    """Steps and foot lift against frequency per swept axis, and the error-map contrast.

    Args:
        sweeps: a frequency sweep at one amplitude per label (e.g. ``"x, 150 V"``).
        contrast: the xy map's contrast per engine, or None.

    Returns:
        The figure (one row of panels: the steps, the lifts, the contrast).
    """
    ncol = 2 + (contrast is not None)
    fig = Figure(figsize=(5.0 * ncol, 4.2), layout="constrained")
    axs = fig.subplots(1, ncol)
    for k, (label, comp) in enumerate(sweeps.items()):
        f = np.array([p.frequency for p in comp.points])
        theta = comp.points[0].axis.value == "theta"
        scale = 1e3 if theta else 1e6
        ls = "-" if k == 0 else "--"
        for eng, res in (("mujoco", comp.mujoco), ("drake", comp.drake)):
            st = dict(STYLE[eng])
            st["label"] = f"{st['label']}, {label}"
            axs[0].plot(f, [r.step_per_cycle * scale for r in res], ls=ls, **st)
            axs[1].plot(f, [r.foot_lift * 1e6 for r in res], ls=ls, **st)
        ref = np.array(comp.reference) * scale
        if np.isfinite(ref).any():
            axs[0].plot(f, ref, "k:", marker="x", label=f"exact Coulomb, {label}")
    thr = comp.mujoco[0].threshold * 1e6
    axs[1].axhline(thr, color="0.5", lw=0.8)
    axs[1].text(f.min(), thr, " rocking threshold W/k_n", va="bottom", fontsize=8)
    axs[1].axhline(0.0, color="0.8", lw=0.6)
    axs[1].set_ylabel("largest foot clearance in the window [um]")
    axs[0].set_ylabel("step per cycle [um; theta: mrad]")
    axs[0].set_title("step per cycle")
    axs[1].set_title("foot lift")
    for a in axs[:2]:
        a.set_xlabel("drive frequency [Hz]")
        a.legend(fontsize=7)
    if contrast is not None:
        ax = axs[2]
        names = list(contrast)
        x = np.arange(len(names))
        fav = [contrast[n].favoured_mean * 100 for n in names]
        mix = [contrast[n].mixed_mean * 100 for n in names]
        ax.bar(x - 0.2, fav, 0.4, label="favoured requests")
        ax.bar(x + 0.2, mix, 0.4, label="mixed requests")
        ax.set_xticks(x, [STYLE.get(n, {}).get("label", n) for n in names])
        ax.set_ylabel("mean |e| / |u| [%]")
        ax.set_title("5 x 5 xy error map")
        ax.legend(fontsize=8)
    return fig
