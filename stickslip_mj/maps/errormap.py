"""Velocity-error maps e(u) = performed - requested measured on the physics through the inverse map.

A requested body velocity u goes through :class:`~stickslip_mj.maps.calibration.InverseMap` to axis
commands, the physics runs them (batched, all cores) and the steady body velocity is measured as
in the calibration; e(u) is the difference, in the body frame (m/s, m/s, rad/s). Nothing random
is added: the Fig. 2 pattern (small error along the favoured axes, large in mixed directions,
where the superposed waveforms clip at the rated voltage) emerges from the contact physics.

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

import dataclasses
import os
import pathlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import remake, shipped
from stickslip_mj.core.schema import (
    ENGINE,
    ISO_DATE,
    SPEED_MAX,
    SPIN_MAX,
    Array,
    Exact,
    Num,
    Numbers,
    Schema,
    Section,
    Text,
)
from stickslip_mj.maps.calibration import NUMERICS, TIMING, InverseMap
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.maps.provenance import check_provenance, made_on
from stickslip_mj.maps.strategies import DEFAULT_DRIVE, DRIVES, DriveStrategy, planner
from stickslip_mj.physics.drive import AXIS_ORDER, Axis
from stickslip_mj.physics.model import BuiltModel, build_model

FORMAT = "stickslip_mj.errormap"
VERSION = 1
PLANES: dict[str, tuple[Axis, Axis]] = {"xy": (Axis.X, Axis.Y), "x-theta": (Axis.X, Axis.THETA),
                                        "y-theta": (Axis.Y, Axis.THETA)}
DEFAULT_MARGIN = 0.1
DEFAULT_AXIS_POINTS = 6
C_FLOOR = 1e-6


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


@dataclass(frozen=True)
class ErrorMapResult:
    """A measured error map over one plane of requests, with the favoured-direction sweep.

    Attributes:
        plane: 'xy', 'x-theta' or 'y-theta'.
        grid_a: requested values of the plane's first axis, (N,).
        grid_b: requested values of the second axis, (N,).
        requested: requested body velocity, (N, N, 3), [i, k] = (grid_a[i], grid_b[k]).
        performed: performed body velocity, (N, N, 3), m/s, m/s, rad/s.
        axis_requested: sweep along the favoured directions, (M, 3).
        axis_performed: its performed velocities, (M, 3).
        axis_spread: their half-window spread, (M, 3).
        constraint: (3)-(4) from the sweep.
        provenance: preset, seed, model hash, inverse-map date, timing, drive strategy.
    """

    plane: str
    grid_a: np.ndarray
    grid_b: np.ndarray
    requested: np.ndarray
    performed: np.ndarray
    axis_requested: np.ndarray
    axis_performed: np.ndarray
    axis_spread: np.ndarray
    constraint: Constraint
    provenance: dict

    @property
    def axes(self) -> tuple[Axis, Axis]:
        """The plane's two axes."""
        return PLANES[self.plane]

    @property
    def drive(self) -> str:
        """The drive strategy it was measured with (maps without the record: superpose)."""
        return str(self.provenance.get("drive", DEFAULT_DRIVE))

    @property
    def error(self) -> np.ndarray:
        """The error performed - requested, (N, N, 3)."""
        return self.performed - self.requested

    @property
    def axis_error(self) -> np.ndarray:
        """The error along the favoured-direction sweep, (M, 3)."""
        return self.axis_performed - self.axis_requested

    @property
    def u_max(self) -> np.ndarray:
        """u^max of (3), (3,), m/s, m/s, rad/s."""
        return self.constraint.u_max

    @property
    def c(self) -> np.ndarray:
        """c_ij of (3), (3, 3), SI."""
        return self.constraint.c

    @property
    def length_scale(self) -> float:
        """L, m: rotation is compared with translation as the foot speed L * omega."""
        return self.constraint.length_scale

    def error_norm(self, *, plane_only: bool = False) -> np.ndarray:
        """|e| with theta as the foot speed at L, (N, N), m/s.

        Args:
            plane_only: only the plane's two components (the error in the plane of the
                request, as in Fig. 2), not all three.
        """
        e = self.error * scale_vector(self.length_scale)
        if plane_only:
            e = e[..., [AXIS_ORDER.index(a) for a in self.axes]]
        return np.linalg.norm(e, axis=-1)

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write errormap.npz atomically (arrays plus a JSON header)."""
        head = dict(plane=self.plane, constraint=self.constraint.as_dict(),
                    provenance=self.provenance)
        arrays = dict(grid_a=self.grid_a, grid_b=self.grid_b, requested=self.requested,
                      performed=self.performed, axis_requested=self.axis_requested,
                      axis_performed=self.axis_performed, axis_spread=self.axis_spread,
                      u_max=self.u_max, c=self.c, c_scaled=self.constraint.c_scaled)
        return SCHEMA.write(path, head, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, *, built: BuiltModel | None = None
             ) -> ErrorMapResult:
        """Read an errormap.npz, checking every field (``SCHEMA``).

        Args:
            path: the file.
            built: if given, the map must have been measured on this model (preset, seed,
                model files, numerical settings where recorded).

        Raises:
            UserError: missing, corrupt or foreign file, a field of the wrong type, shape or
                range or inconsistent with the others (the message names it), or a map measured
                on another model than ``built``.
        """
        path = pathlib.Path(path)
        data = SCHEMA.read(path, hint="make it with `stickslip errormap`")
        h, d = data.header, data.arrays
        if built is not None:
            check_provenance(h["provenance"], built, what="error map", path=path,
                             made="measured",
                             fix=remake(path, f"stickslip errormap --preset "
                                              f"{built.preset.name} --plane {h['plane']} "
                                              f"--grid {len(d['grid_a'])}", folder=True))
        con = h["constraint"]
        constraint = Constraint(d["u_max"], d["c"], d["c_scaled"], np.array(con["exists"], bool),
                                float(con["margin"]), float(con["length_scale"]))
        return cls(h["plane"], d["grid_a"], d["grid_b"], d["requested"], d["performed"],
                   d["axis_requested"], d["axis_performed"], d["axis_spread"], constraint,
                   h["provenance"])


_VELOCITY = (SPEED_MAX, SPEED_MAX, SPIN_MAX)
_NEGATIVE = tuple(-v for v in _VELOCITY)
_UNITS = ("m/s", "m/s", "rad/s")
# (4) holds where sum_i c~_ij < 1; the sum is recomputed here in another order, so it may differ
# from the one favoured_constraint compared with 1 by a few ulp.
_SUM_SLACK = 1e-12


def _check_grids(h: dict, a: dict) -> str | None:
    """The grids within their axes' bounds, ``requested`` the plane grid, the sweep one-axis."""
    ia, ib = (AXIS_ORDER.index(x) for x in PLANES[h["plane"]])
    for name, j in (("grid_a", ia), ("grid_b", ib)):
        top = float(np.max(np.abs(a[name])))
        if top > _VELOCITY[j]:
            return (f"array {name!r} reaches |u_{AXIS_ORDER[j].value}| = {top:.6g} "
                    f"{_UNITS[j]}; at most {_VELOCITY[j]:g} {_UNITS[j]} is physical")
    want = np.zeros_like(a["requested"])
    want[:, :, ia], want[:, :, ib] = a["grid_a"][:, None], a["grid_b"][None, :]
    if not np.array_equal(a["requested"], want):
        i, k, _ = (int(v) for v in np.argwhere(a["requested"] != want)[0])
        return (f"array 'requested' at [{i}, {k}] is {a['requested'][i, k].tolist()}; the "
                f"{h['plane']} grid (grid_a[{i}], grid_b[{k}]) gives {want[i, k].tolist()}")
    ones = np.count_nonzero(a["axis_requested"], axis=1)
    if np.any(ones != 1):
        i = int(np.flatnonzero(ones != 1)[0])
        return (f"array 'axis_requested' row {i} = {a['axis_requested'][i].tolist()} is not "
                f"along one favoured direction (exactly one non-zero component)")
    return None


def _check_constraint(h: dict, a: dict) -> str | None:
    """The header's constraint agrees with the arrays, and (3)-(4) hold where it exists."""
    con = h["constraint"]
    for key in ("u_max", "c", "c_scaled"):
        head = np.array(con[key], dtype=float)  # JSON null (no bound) reads as NaN
        differ = ~((head == a[key]) | (np.isnan(head) & np.isnan(a[key])))
        if differ.any():
            idx = tuple(int(i) for i in np.argwhere(differ)[0])
            at = "".join(f"[{i}]" for i in idx)
            return (f"header field constraint.{key}{at} = {head[idx]:.6g} disagrees with array "
                    f"{key!r} {list(idx)} = {a[key][idx]:.6g}")
    sc = scale_vector(float(con["length_scale"]))
    for j, axis in enumerate(AXIS_ORDER):
        exists = con["exists"][j]
        for key in ("c", "c_scaled"):
            finite = np.isfinite(a[key][:, j])
            if (exists and not finite.all()) or (not exists and finite.any()):
                return (f"array {key!r} column {j} ({axis.value}) is {a[key][:, j].tolist()}, "
                        f"but header field constraint.exists[{j}] = {str(exists).lower()}")
        if exists != bool(a["u_max"][j] > 0):
            return (f"header field constraint.exists[{j}] = {str(exists).lower()}, but "
                    f"u_max[{j}] = {a['u_max'][j]:.6g}")
        if not exists:
            continue
        if not np.allclose(a["c_scaled"][:, j], a["c"][:, j] * sc / sc[j], rtol=1e-12, atol=0):
            return (f"array 'c_scaled' column {j} is not 'c' made dimensionless with "
                    f"constraint.length_scale = {con['length_scale']:g} m")
        total = float(a["c_scaled"][:, j].sum())
        if not total < 1 + _SUM_SLACK:
            return (f"array 'c_scaled' column {j} ({axis.value}) sums to {total:.6g}; where "
                    f"u_max exists, condition (4) holds: the sum is < 1")
    return None


# Every field of an error-map file. The provenance fields besides preset and model hash are
# optional: synthetic maps (tests) and maps written before numerics were recorded lack some.
SCHEMA = Schema(
    what="error map", format=FORMAT, version=VERSION,
    fields=(
        Text("plane", choices=tuple(PLANES)),
        Section("constraint", (
            Numbers("u_max", (3,), 0, _VELOCITY, _UNITS),
            Numbers("c", (3, 3), 0, None, nullable_items=True),
            Numbers("c_scaled", (3, 3), 0, 1, nullable_items=True),
            Numbers("exists", (3,), flags=True),
            Num("margin", 0, None),
            Num("length_scale", 0, 1, "m", lo_open=True),
            Exact("axes", [a.value for a in AXIS_ORDER]),
        )),
        Section("provenance", (
            ENGINE,
            Text("preset"),
            Text("model_hash"),
            Num("seed", integer=True, required=False, nullable=True),
            Text("inverse_map_date", **ISO_DATE, required=False, nullable=True),
            dataclasses.replace(TIMING, required=False),
            dataclasses.replace(NUMERICS, required=False),
            # The drive strategy (maps.strategies); maps written before it was recorded lack
            # it and were measured with superpose.
            Text("drive", choices=DRIVES, required=False),
        )),
    ),
    arrays=(
        Array("grid_a", ("na",), -SPIN_MAX, SPIN_MAX, increasing=True),
        Array("grid_b", ("nb",), -SPIN_MAX, SPIN_MAX, increasing=True),
        Array("requested", ("na", "nb", 3), _NEGATIVE, _VELOCITY, _UNITS),
        Array("performed", ("na", "nb", 3), _NEGATIVE, _VELOCITY, _UNITS),
        Array("axis_requested", ("m", 3), _NEGATIVE, _VELOCITY, _UNITS),
        Array("axis_performed", ("m", 3), _NEGATIVE, _VELOCITY, _UNITS),
        Array("axis_spread", ("m", 3), 0, _VELOCITY, _UNITS),
        Array("u_max", (3,), 0, _VELOCITY, _UNITS),
        Array("c", (3, 3), 0, None, nan_ok=True),
        Array("c_scaled", (3, 3), 0, 1, nan_ok=True),
    ),
    minimum={"na": 2, "nb": 2, "m": 1},
    checks=(_check_grids, _check_constraint),
)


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


def sweep_constraint(built: BuiltModel, inverse: InverseMap, requested: np.ndarray,
                     performed: np.ndarray, spread: np.ndarray, *,
                     margin: float = DEFAULT_MARGIN) -> Constraint:
    """(3)-(4) from a favoured-direction sweep together with the calibration's own runs.

    Args:
        built: the physics model.
        inverse: the inverse map the sweep ran through.
        requested: the sweep's requests (:func:`axis_requests`), (m, 3).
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


def measure_constraint(built: BuiltModel, inverse: InverseMap, *,
                       axis_points: int = DEFAULT_AXIS_POINTS, margin: float = DEFAULT_MARGIN,
                       nthread: int = 0, progress: Callable[[float], None] | None = None,
                       measurer: Callable[..., Measured] = measure,
                       drive: str | DriveStrategy = DEFAULT_DRIVE) -> Constraint:
    """Measure (3)-(4) alone: the favoured-direction sweep of :func:`measure_errormap`, no plane.

    Args:
        built: the physics model (the one ``inverse`` was calibrated on).
        inverse: the inverse map.
        axis_points: points per favoured half-direction, >= 2.
        margin: see :func:`favoured_constraint`.
        nthread: worker threads (0: all cores).
        progress: called with the share done.
        measurer: see :func:`measure_requests`.
        drive: see :func:`measure_requests`.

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
        margin: see :func:`favoured_constraint`.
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


def shipped_errormaps(built: BuiltModel, planes: tuple[str, ...] | None = None
                      ) -> list[ErrorMapResult]:
    """The shipped error maps of ``built``'s preset (stickslip_mj/data), each checked against it.

    Args:
        built: the model in use.
        planes: the planes wanted, in this order (default all, by name); absent ones are skipped.

    Returns:
        The maps found, possibly none.

    Raises:
        UserError: a shipped map that is corrupt or was measured on another model.
    """
    planes = tuple(sorted(PLANES)) if planes is None else planes
    paths = [shipped("errormap", built.preset.name, plane) for plane in planes]
    return [ErrorMapResult.load(p, built=built) for p in paths if p.is_file()]


def shipped_constraint(preset: str, *, built: BuiltModel | None = None) -> Constraint | None:
    """(3)-(4) of the shipped error map of ``preset`` (the xy plane first), or None if none.

    Args:
        preset: the preset's name.
        built: the model in use, if it is built already (e.g. a navigation scene of the preset,
            which carries the robot's preset and model hash); default ``build_model(preset)``.

    Raises:
        UserError: the shipped map is corrupt or was measured on another model than the current.
    """
    built = build_model(preset) if built is None else built
    for plane in ("xy", *sorted(set(PLANES) - {"xy"})):
        if shipped("errormap", preset, plane).is_file():
            return shipped_errormaps(built, (plane,))[0].constraint
    return None
