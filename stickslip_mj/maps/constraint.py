"""Conditions (3)-(4) from measurements along the favoured directions: u_j^max and c_ij.

Conditions (3)-(4) are evaluated on a sweep along each favoured direction j (both signs, from
the mode switch to the calibrated limit) together with the calibration's own runs (see
:func:`calibration_points`): with r_ij(u) = (|e_i(u o sigma_j)| + s_i) / |u_j| at the measured
points (s_i: the measurement's half-window spread, its own uncertainty), c_ij = (1 + margin) *
max r_ij over the points with |u_j| <= u_j^max, and u_j^max is the largest measured speed for
which sum_i c~_ij < 1. The units of c_ij are those of e_i over those of u_j (c_theta,x in rad/m,
c_x,theta in m/rad); the sum in (4) is taken on the dimensionless c~_ij, with rotation converted
to the foot speed at the leg radius L (10 mm): c~_theta,x = L c_theta,x, c~_x,theta = c_x,theta
/ L. The margin (default 10 %) covers the speeds between the measured points; the along-axis
c_jj is at least (1 + margin) rho_j, the calibration's own relative accuracy (between
calibration points the along-axis error is known only to that). Where even the lowest measured
speed breaks (4), u_j^max = 0 and c_:j is NaN: no such bound exists. A c that would be 0 is
floored at C_FLOOR: (4) needs c > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.drive import AXIS_ORDER
from stickslip_mj.physics.model import BuiltModel

DEFAULT_MARGIN = 0.1
C_FLOOR = 1e-6


def calibration_points(inverse: InverseMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The calibration's own runs as favoured-direction error data, (6*N, 3) arrays.

    Returns (requested, performed, spread).

    Each calibration run is the map's command for its own speed (PCHIP interpolates), so it is
    a measurement of e(u o sigma_j) at that speed, with the along-axis error zero by
    construction; its cross-axis velocities sample c_ij on the calibration's denser grid.
    """
    cal = inverse.calibration
    lim = inverse.u_limits
    req, perf, spread = [], [], []
    for h, hm in enumerate(inverse.halves):
        j = AXIS_ORDER.index(hm.axis)
        k = int(np.sum(hm.speed <= lim[j]))  # only speeds the map accepts in both signs
        r = np.zeros((k, 3))
        r[:, j] = hm.sign * hm.speed[:k]
        v = cal.velocity[h, :k].copy()
        v[:, j] = r[:, j]
        req.append(r)
        perf.append(v)
        spread.append(cal.repeat[h, :k])
    return np.concatenate(req), np.concatenate(perf), np.concatenate(spread)


def scale_vector(length_scale: float) -> np.ndarray:
    """Factors that turn (m/s, m/s, rad/s) into comparable speeds (rad/s times L), (3,)."""
    return np.array([1.0, 1.0, length_scale])


@dataclass(frozen=True)
class Constraint:
    """Conditions (3)-(4) along the favoured directions.

    Attributes:
        u_max: largest |u_j| for which (3)-(4) hold, (3,), m/s, m/s, rad/s (0 where none).
        c: c_ij, row i the error component, column j the direction, (3, 3), SI (units of e_i
            per unit of u_j); NaN columns where none exists.
        c_scaled: the same, dimensionless with rotation at the leg radius, (3, 3).
        exists: whether a u_j^max > 0 exists, (3,).
        margin: inflation of the measured ratios.
        length_scale: L, m.
    """

    u_max: np.ndarray
    c: np.ndarray
    c_scaled: np.ndarray
    exists: np.ndarray
    margin: float
    length_scale: float

    @property
    def ok(self) -> np.ndarray:
        """Alias of ``exists``, (3,) bool."""
        return self.exists

    def as_dict(self) -> dict:
        """JSON-ready form (NaN as None)."""
        def clean(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]
        return dict(u_max=[float(v) for v in self.u_max], c=clean(self.c),
                    c_scaled=clean(self.c_scaled), exists=[bool(v) for v in self.exists],
                    margin=self.margin, length_scale=self.length_scale,
                    axes=[a.value for a in AXIS_ORDER])


def favoured_constraint(requested: np.ndarray, performed: np.ndarray, *, length_scale: float,
                        margin: float = DEFAULT_MARGIN,
                        accuracy: np.ndarray | None = None,
                        spread: np.ndarray | None = None) -> Constraint:
    """u_j^max and c_ij of (3)-(4) from measurements along the favoured directions.

    Args:
        requested: requests with one non-zero component each, (n, 3).
        performed: the performed velocities, (n, 3).
        length_scale: L for the dimensionless sum, m.
        margin: c_ij = (1 + margin) * the largest measured ratio.
        accuracy: the calibration's relative along-axis accuracy rho_j, (3,); c_jj is at least
            (1 + margin) * rho_j, since between calibration points the along-axis error is
            only known to that accuracy (default none).
        spread: the measurement's half-window spread per point, (n, 3); the ratio is taken of
            |e_i| + spread_i, the error with its measured uncertainty (default none).

    Returns:
        The constraint (see the module docstring).
    """
    req, perf = np.asarray(requested, float), np.asarray(performed, float)
    err = np.abs(perf - req)
    if spread is not None:
        err = err + np.abs(np.asarray(spread, float))
    sc = scale_vector(length_scale)
    u_max, c, cs, ok = np.zeros(3), np.full((3, 3), np.nan), np.full((3, 3), np.nan), np.zeros(3,
                                                                                          bool)
    for j in range(3):
        on = (np.abs(req[:, j]) > 0) & (np.sum(req != 0, axis=1) == 1)
        if not on.any():
            continue
        speed = np.abs(req[on, j])
        ratio = err[on] / speed[:, None]  # (m, 3), units of e_i per unit of u_j
        order = np.argsort(speed, kind="stable")
        speed, ratio = speed[order], ratio[order]
        running = (1 + margin) * np.maximum.accumulate(ratio, axis=0)
        running = np.maximum(running, C_FLOOR * sc[j] / sc)
        if accuracy is not None:
            running[:, j] = np.maximum(running[:, j], (1 + margin) * float(accuracy[j]))
        total = (running * sc[None, :] / sc[j]).sum(axis=1)
        # judge each distinct speed at its last point, so both signs are in the max
        last = np.searchsorted(speed, np.unique(speed), side="right") - 1
        good = np.flatnonzero(np.cumprod(total[last] < 1.0))
        if good.size == 0:
            continue
        k = int(last[good[-1]])
        u_max[j] = speed[k]
        c[:, j] = running[k]
        cs[:, j] = running[k] * sc / sc[j]
        ok[j] = True
    return Constraint(u_max, c, cs, ok, float(margin), float(length_scale))


def sweep_constraint(built: BuiltModel, inverse: InverseMap, requested: np.ndarray,
                     performed: np.ndarray, spread: np.ndarray, *,
                     margin: float = DEFAULT_MARGIN) -> Constraint:
    """(3)-(4) from a favoured-direction sweep together with the calibration's own runs.

    Args:
        built: the physics model.
        inverse: the inverse map the sweep ran through.
        requested: the sweep's requests (:func:`stickslip_mj.maps.errormap.axis_requests`), (m, 3).
        performed: their performed velocities, (m, 3).
        spread: their half-window spread, (m, 3).
        margin: see :func:`favoured_constraint`.

    Returns:
        The constraint.
    """
    creq, cperf, cspread = calibration_points(inverse)
    return favoured_constraint(np.concatenate([requested, creq]),
                               np.concatenate([performed, cperf]),
                               length_scale=built.preset.robot.leg_radius, margin=margin,
                               accuracy=inverse.relative_accuracy,
                               spread=np.concatenate([spread, cspread]))
