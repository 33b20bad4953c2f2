"""Velocity-error maps e(u) = performed - requested measured on the physics through the inverse map.

A requested body velocity u goes through :class:`~stickslip_mj.maps.calibration.InverseMap` to axis
commands, the physics runs them (batched, all cores) and the steady body velocity is measured as
in the calibration; e(u) is the difference, in the body frame (m/s, m/s, rad/s). Nothing random
is added: the Fig. 2 pattern (small error along the favoured axes, large in mixed directions,
where the superposed waveforms clip at the rated voltage) emerges from the contact physics.

The requests are the plane grid (:func:`plane_requests`) and the favoured-direction sweep
(:func:`axis_requests`); conditions (3)-(4) are drawn from the sweep in
:mod:`stickslip_mj.maps.constraint`, and the result is an
:class:`~stickslip_mj.maps.errormap_result.ErrorMapResult`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.constraint import DEFAULT_MARGIN, Constraint, sweep_constraint
from stickslip_mj.maps.errormap_result import PLANES, ErrorMapResult
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.maps.provenance import made_on
from stickslip_mj.maps.strategies import DEFAULT_DRIVE, DriveStrategy, planner
from stickslip_mj.physics.drive import AXIS_ORDER
from stickslip_mj.physics.model import BuiltModel

DEFAULT_AXIS_POINTS = 6


def measure_errors(built: BuiltModel, inverse: InverseMap, u: np.ndarray, *,
                   timing: Timing | None = None, nthread: int = 0,
                   progress: Callable[[float], None] | None = None,
                   drive: str | DriveStrategy = DEFAULT_DRIVE) -> np.ndarray:
    """Performed steady body velocity per requested u, (n, 3); see :func:`measure_requests`."""
    return measure_requests(built, inverse, u, timing=timing, nthread=nthread,
                            progress=progress, drive=drive).velocity


def measure_requests(built: BuiltModel, inverse: InverseMap, u: np.ndarray, *,
                     timing: Timing | None = None, nthread: int = 0,
                     progress: Callable[[float], None] | None = None,
                     measurer: Callable[..., Measured] = measure,
                     drive: str | DriveStrategy = DEFAULT_DRIVE) -> Measured:
    """Performed steady body velocity for each requested u, through the inverse map.

    Args:
        built: the physics model.
        inverse: the map used to turn u into commands.
        u: requested body velocities, (n, 3), m/s, m/s, rad/s (within ``inverse.u_limits``).
        timing: measurement timing (default the calibration's).
        nthread: worker threads (0: all cores).
        progress: called with the share done.
        measurer: what measures the drives, with ``measure``'s arguments (default ``measure``;
            see :func:`stickslip_mj.maps.tasks.swept_measure`).
        drive: the drive strategy (:mod:`stickslip_mj.maps.strategies`; default superpose,
            the inverse map's own commands).

    Returns:
        Performed body velocities and their half-window spread, (n, 3) each.

    Raises:
        UserError: an unknown drive, or a request beyond the calibrated range.
    """
    u = np.atleast_2d(np.asarray(u, dtype=float))
    plan = planner(inverse, built.preset.robot, drive)
    cmds = [plan.commands(row) for row in u]
    return measurer(built, cmds, timing=timing or inverse.calibration.timing, nthread=nthread,
                    progress=progress)


def axis_runs(points: int) -> int:
    """Measurement runs of :func:`axis_requests`: ``points`` speeds per favoured half."""
    return 6 * int(points)


def axis_requests(inverse: InverseMap, points: int = DEFAULT_AXIS_POINTS) -> np.ndarray:
    """Requests along each favoured direction, both signs, mode switch to limit, (6*points, 3)."""
    if int(points) != points or points < 2:
        raise UserError(f"axis points {points!r} is not accepted; give an integer >= 2")
    lim, lo = inverse.u_limits, inverse.mode_switch
    rows = []
    for j in range(3):
        for sign in (1, -1):
            for s in np.linspace(lo[j], lim[j], int(points)):
                r = np.zeros(3)
                r[j] = sign * s
                rows.append(r)
    return np.array(rows)


def plane_requests(inverse: InverseMap, plane: str, n: int,
                   span: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                     np.ndarray]:
    """The (N, N, 3) grid of requests over a plane, spanning +-span (default the limits).

    Raises:
        UserError: unknown plane, n < 2, or a span beyond the calibrated range.
    """
    if plane not in PLANES:
        raise UserError(f"unknown plane {plane!r}; accepted: {', '.join(PLANES)}")
    if int(n) != n or n < 2:
        raise UserError(f"grid {n!r} is not accepted; give an integer >= 2")
    ia, ib = (AXIS_ORDER.index(a) for a in PLANES[plane])
    lim = inverse.u_limits
    sa, sb = (lim[ia], lim[ib]) if span is None else (float(span[0]), float(span[1]))
    for s, i in ((sa, ia), (sb, ib)):
        if not (np.isfinite(s) and 0 < s <= lim[i] * (1 + 1e-12)):
            raise UserError(f"span {s:g} for u_{AXIS_ORDER[i].value} is outside the calibrated "
                            f"range (0, {lim[i]:.6g}]")
    ga, gb = np.linspace(-sa, sa, int(n)), np.linspace(-sb, sb, int(n))
    req = np.zeros((int(n), int(n), 3))
    req[:, :, ia] = ga[:, None]
    req[:, :, ib] = gb[None, :]
    return ga, gb, req


def measure_constraint(built: BuiltModel, inverse: InverseMap, *,
                       axis_points: int = DEFAULT_AXIS_POINTS, margin: float = DEFAULT_MARGIN,
                       nthread: int = 0, progress: Callable[[float], None] | None = None,
                       measurer: Callable[..., Measured] = measure,
                       drive: str | DriveStrategy = DEFAULT_DRIVE) -> Constraint:
    """Measure (3)-(4) alone: the favoured-direction sweep of :func:`measure_errormap`, no plane.

    The arguments are those of :func:`measure_errormap` without the plane's (``plane``, ``n``,
    ``span``).

    Returns:
        u_max and c.
    """
    ax = axis_requests(inverse, axis_points)
    meas = measure_requests(built, inverse, ax, nthread=nthread, progress=progress,
                            measurer=measurer, drive=drive)
    return sweep_constraint(built, inverse, ax, meas.velocity, meas.repeat, margin=margin)


def measure_errormap(built: BuiltModel, inverse: InverseMap, plane: str, n: int, *,
                     span: tuple[float, float] | None = None,
                     axis_points: int = DEFAULT_AXIS_POINTS, margin: float = DEFAULT_MARGIN,
                     nthread: int = 0, progress: Callable[[float], None] | None = None,
                     measurer: Callable[..., Measured] = measure,
                     drive: str | DriveStrategy = DEFAULT_DRIVE) -> ErrorMapResult:
    """Measure e(u) over an N x N plane of requests and along the favoured directions.

    Args:
        built: the physics model (the one ``inverse`` was calibrated on).
        inverse: the inverse map.
        plane: 'xy', 'x-theta' or 'y-theta'.
        n: grid points per axis, >= 2.
        span: half-widths of the plane (default the calibrated limits), SI.
        axis_points: points per favoured half-direction for (3)-(4), >= 2.
        margin: see :func:`~stickslip_mj.maps.constraint.favoured_constraint`.
        nthread: worker threads (0: all cores).
        progress: called with the share done.
        measurer: see :func:`measure_requests`.
        drive: the drive strategy, see :func:`measure_requests`; recorded in the provenance.

    Returns:
        The map with u_max and c.
    """
    ga, gb, req = plane_requests(inverse, plane, n, span)
    ax = axis_requests(inverse, axis_points)
    flat = req.reshape(-1, 3)
    meas = measure_requests(built, inverse, np.concatenate([flat, ax]), nthread=nthread,
                            progress=progress, measurer=measurer, drive=drive)
    perf = meas.velocity
    nn = flat.shape[0]
    con = sweep_constraint(built, inverse, ax, perf[nn:], meas.repeat[nn:], margin=margin)
    p = built.preset
    prov = dict(made_on(built),
                inverse_map_date=inverse.provenance.get("date"),
                timing=dataclasses.asdict(inverse.calibration.timing),
                drive=planner(inverse, p.robot, drive).strategy.value)
    return ErrorMapResult(plane, ga, gb, req, perf[:nn].reshape(req.shape), ax, perf[nn:],
                          meas.repeat[nn:], con, prov)
