"""Figure of a robustness study: per-robot outcomes of each law, u_max and sum c of (3)-(4)."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from matplotlib.figure import Figure


class StudyData(Protocol):
    """What the figure reads of a study (``stickslip_mj.apps.study.StudyResult`` has it)."""

    @property
    def laws(self) -> tuple[str, ...]:
        """Controller kinds, (L,)."""

    @property
    def seeds(self) -> np.ndarray:
        """Build seeds, (S,)."""

    @property
    def time_to_100um(self) -> np.ndarray:
        """First time within 100 um, (S, L), s; NaN if never."""

    @property
    def final_distance(self) -> np.ndarray:
        """Final distance to the goal, (S, L), m."""

    @property
    def success(self) -> np.ndarray:
        """Success per robot and law, (S, L), bool."""

    @property
    def u_max(self) -> np.ndarray:
        """u_max of (3)-(4), (S, 3), m/s, m/s, rad/s."""

    @property
    def c_sum(self) -> np.ndarray:
        """Sum of the dimensionless c of (4) per direction, (S, 3); NaN where none."""


def _jitter(n: int, width: float = 0.12) -> np.ndarray:
    """Fixed horizontal offsets that keep n points apart (no randomness)."""
    return np.linspace(-width, width, n) if n > 1 else np.zeros(n)


def plot_study(data: StudyData, *, axes: np.ndarray | None = None,
               length_scale: float = 0.010) -> dict:
    """Four panels: time to 100 um and final distance per law, u_max and sum c per axis.

    Each robot is one dot; a robot that never came within 100 um is a cross at the top of the
    first panel. The legend of the first panel gives each law's success rate.

    Args:
        data: the study.
        axes: four axes to draw on (default a new Figure's 2 x 2).
        length_scale: L, m: u_max of theta is shown as the foot speed L * omega, mm/s.

    Returns:
        {'axes': (4,) array of Axes, 'time': list of PathCollection, 'failed': list of
        PathCollection, 'distance': list of PathCollection, 'u_max': list of PathCollection,
        'c_sum': list of PathCollection}.
    """
    if axes is None:
        fig = Figure(figsize=(10.0, 7.0), layout="constrained")
        axes = np.asarray(fig.subplots(2, 2)).ravel()
    axes = np.asarray(axes).ravel()
    if axes.size != 4:
        raise ValueError("plot_study draws on four axes")
    a_t, a_d, a_u, a_c = axes
    t, d, ok = data.time_to_100um, data.final_distance, data.success
    n = len(data.seeds)
    dx = _jitter(n)
    out: dict = dict(axes=axes, time=[], failed=[], distance=[], u_max=[], c_sum=[])
    laws = list(data.laws)
    top = np.nanmax(t) if np.isfinite(t).any() else 1.0
    for k, law in enumerate(laws):
        rate = float(ok[:, k].mean()) if n else 0.0
        hit = np.isfinite(t[:, k])
        out["time"].append(a_t.scatter(k + dx[hit], t[hit, k], s=18,
                                       label=f"{law}: {ok[:, k].sum()}/{n} succeed "
                                             f"({100 * rate:.0f}%)"))
        out["failed"].append(a_t.scatter(k + dx[~hit], np.full((~hit).sum(), 1.05 * top),
                                         marker="x", color="0.3"))
        out["distance"].append(a_d.scatter(k + dx, np.maximum(d[:, k], 1e-12), s=18))
    for a in (a_t, a_d):
        a.set_xticks(range(len(laws)), laws)
        a.set_xlim(-0.5, len(laws) - 0.5)
    a_t.set_ylabel("time to 100 um (s); x: never")
    a_t.set_title("Section IV on each robot: time to 100 um", fontsize=9)
    a_t.set_ylim(0, 1.15 * top)
    a_t.legend(fontsize=7, loc="best")
    a_d.set_yscale("log")
    a_d.axhline(1e-4, color="0.6", lw=0.8, ls="--")
    a_d.set_ylabel("final distance to the goal (m)")
    a_d.set_title("final distance (dashed: 100 um)", fontsize=9)
    scale = np.array([1e3, 1e3, 1e3 * length_scale])
    u = data.u_max * scale
    c = data.c_sum
    for j in range(3):
        out["u_max"].append(a_u.scatter(j + dx, u[:, j], s=18))
        out["c_sum"].append(a_c.scatter(j + dx, c[:, j], s=18))
    ticks = ["x", "y", f"theta (x L = {length_scale * 1e3:g} mm)"]
    for a in (a_u, a_c):
        a.set_xticks(range(3), ticks)
        a.set_xlim(-0.5, 2.5)
    a_u.set_ylabel("u_max of (3)-(4) (mm/s)")
    a_u.set_title("u_max per favoured direction", fontsize=9)
    a_c.axhline(1.0, color="0.6", lw=0.8, ls="--")
    a_c.set_ylabel("sum_i c~_ij")
    a_c.set_title("sum of the dimensionless c of (4) (dashed: 1)", fontsize=9)
    return out
