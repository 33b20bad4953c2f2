"""The whole velocity space on the physics: e(u), favoured half-directions, a learned map.

Measured e(u) over 26 directions, the favoured half-directions the physics gives, and a learned
inverse map for any reachable request.

**Measurement** (:func:`measure_whole_space`). The requests are the 26 directions of the cube in
the space normalised by the calibrated limits, ``u = s * p * U`` with ``p`` in {-1, 0, 1}^3 (the
6 axes, 12 face and 8 corner diagonals, :data:`PATTERNS`), ``U = InverseMap.u_limits`` and the
shares ``s`` in :data:`SHARES`, plus seeded random points inside the box. Each goes through one
drive strategy (maps.strategies; default ``vector``, the one with the smallest mixed-direction
error, docs/drive_strategies.md) and is measured by the one steady-motion measurement
(maps.measure), as the calibration is.

**Favoured half-directions** (:func:`favoured_set`). In the law's scaled space
``v = (u_x, u_y, L u_theta)`` (L the leg radius), direction k's error ratio at share s is
``|S e| / |S u|`` (with the measurement's half-window spread added to |e|, as for (3)); its
``c_k(s)`` is (1 + margin) times the running maximum over the shares up to s. Direction k is
favoured up to the largest share whose ``c_k`` stays below the threshold at every share up to
it: its speed ``V_k`` is that request's ``|S u|``. This is (3) along a direction (the norm form
of Proposition 1', docs/navigation.md): with ``c_k < kappa / h`` at equal speeds the law descends.

**Learned inverse map** (:class:`WholeSpaceMap`). The measured response (request -> performed),
normalised by ``U``, with the origin, is fitted by ``scipy.interpolate.RBFInterpolator`` (thin
plate spline, linear tail, smoothing chosen by leave-one-out); for a target u a fixed-point
refinement on the fitted response finds the request whose performed velocity is u, and the
strategy's planner turns it into commands. The
reachable set is the convex hull of the performed velocities (``scipy.spatial.Delaunay``); a
target outside it is refused in one line, or (``saturate``) scaled down along its ray to the hull.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import pathlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial import Delaunay

from controllers import HalfDirections, cube_directions, spanning_constant
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import remake, shipped
from stickslip_mj.core.schema import (
    ISO_DATE,
    Array,
    Num,
    Schema,
    Text,
    velocities,
)
from stickslip_mj.maps.calibration import TIMING, InverseMap
from stickslip_mj.maps.constraint import DEFAULT_MARGIN, scale_vector
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.maps.provenance import check_provenance, made_on, made_on_section
from stickslip_mj.maps.strategies import BEST_DRIVE, DRIVES, DrivePlanner, planner
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import BuiltModel

FORMAT = "stickslip_mj.whole_space"
VERSION = 1


PATTERNS = np.sign(cube_directions().vectors)
"""The 26 directions of the cube in normalised requests, (26, 3), entries -1, 0, 1, axes first
(+x, -x, +y, -y, +theta, -theta; the order of controllers.cube_directions)."""
SHARES = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
"""Shares of the box corner along each direction (1: every active axis at its limit)."""
DEFAULT_DRIVE = BEST_DRIVE
DEFAULT_INTERIOR = 100
"""Seeded random requests inside the box besides the directions (they fill the map's interior)."""
FAVOURED_THRESHOLD = 0.4
"""c_k below which a direction is favoured: under kappa / h = 0.577 / 1.5 = 0.385 ... 0.886 / 1.5
= 0.591 for sets between the six axes and all 26 (Proposition 1' at equal speeds, with the
physics loop's hysteresis h = 1.5), so a favoured set that spans as the axes do or better meets
(4') with about the hysteresis' margin for unequal speeds."""
# Fixed-point steps of the inverse: with F's Jacobian within ~30% of the identity the error
# contracts by ~0.3 a step, so 30 steps take it below 1e-15 of the target.
FIXED_POINT_STEPS = 30
# Leave-one-out chooses the RBF smoothing among these (normalised units; 0 interpolates).
SMOOTHINGS = (0.0, 1e-4, 1e-3, 1e-2, 1e-1)


@dataclass(frozen=True)
class WholeSpaceData:
    """Measured steady velocities over the whole space.

    Attributes:
        requested: requests, (n, 3), m/s, m/s, rad/s.
        performed: performed steady velocities, (n, 3).
        spread: their half-window spread, (n, 3).
        direction: index into PATTERNS, -1 for an interior point, (n,).
        share: the share of the box corner (interior points: their largest normalised
            component), (n,).
        u_scale: the normalisation U (the inverse map's u_limits when measured), (3,).
        provenance: preset, seed, model hash, numerics, timing, drive, date, length_scale.
    """

    requested: np.ndarray
    performed: np.ndarray
    spread: np.ndarray
    direction: np.ndarray
    share: np.ndarray
    u_scale: np.ndarray
    provenance: dict

    @property
    def drive(self) -> str:
        """The drive strategy the requests went through."""
        return str(self.provenance["drive"])

    @property
    def length_scale(self) -> float:
        """L, m: rotation compared with translation as the foot speed L * omega."""
        return float(self.provenance["length_scale"])

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write whole.npz atomically (arrays plus a JSON header)."""
        arrays = {f: getattr(self, f) for f in ("requested", "performed", "spread", "direction",
                                                 "share", "u_scale")}
        return SCHEMA.write(path, dict(provenance=self.provenance), arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, *, built: BuiltModel | None = None
             ) -> WholeSpaceData:
        """Read a whole.npz, checking every field, and (with ``built``) its provenance.

        Raises:
            UserError: missing, corrupt or foreign file, or measured on another model.
        """
        path = pathlib.Path(path)
        data = SCHEMA.read(path, hint="make it with `stickslip calibrate --space whole`")
        prov = data.header["provenance"]
        if built is not None:
            check_provenance(prov, built, what="whole-space map", path=path, made="measured",
                             fix=remake(path, f"stickslip calibrate --space whole --preset "
                                              f"{built.preset.name}"))
        a = data.arrays
        return cls(a["requested"], a["performed"], a["spread"], a["direction"].astype(int),
                   a["share"], a["u_scale"], prov)

    @classmethod
    def for_model(cls, built: BuiltModel) -> WholeSpaceData:
        """The shipped whole-space map of ``built.preset.name``, checked against ``built``."""
        return cls.load(shipped("whole", built.preset.name), built=built)


# The requests are made from u_scale by one multiplication each (whole_space_requests), so a
# file's requests equal the ones remade from its own u_scale, share and direction to rounding;
# 1e-12 relative refuses any edit (a swap with the performed velocities, a rescaled table) and
# leaves room for a file written by another numpy.
_REQUEST_RTOL = 1e-12


def _check_rows(h: dict, a: dict) -> str | None:
    d = a["direction"]
    if np.any((d < -1) | (d >= len(PATTERNS))) or np.any(d != np.round(d)):
        return f"direction must be integers from -1 to {len(PATTERNS) - 1}"
    req, share, scale = a["requested"], a["share"], a["u_scale"]
    if np.any(scale <= 0):  # it normalises every request: a zero divides by zero later
        j = int(np.flatnonzero(scale <= 0)[0])
        return f"array 'u_scale' [{j}] = {scale[j]:.6g}; the normalisation must be > 0"
    if np.any(share[d >= 0] <= 0):
        i = int(np.flatnonzero((d >= 0) & (share <= 0))[0])
        return f"array 'share' [{i}] = {share[i]:.6g} along direction {int(d[i])}; give > 0"
    want = np.where((d >= 0)[:, None], share[:, None] * PATTERNS[d.astype(int)] * scale, req)
    inner = d < 0
    norm = np.max(np.abs(req[inner] / scale), axis=1) if inner.any() else np.zeros(0)
    bad = ~np.isclose(req, want, rtol=_REQUEST_RTOL, atol=0).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        return (f"array 'requested' row {i} = {req[i].tolist()} is not share {share[i]:.6g} x "
                f"direction {int(d[i])} x u_scale = {want[i].tolist()}: the table does not "
                f"match its header arrays (edited, rescaled or swapped with 'performed')")
    off = ~np.isclose(norm, share[inner], rtol=_REQUEST_RTOL, atol=0)
    if off.any():
        i = int(np.flatnonzero(inner)[np.flatnonzero(off)[0]])
        return (f"array 'share' [{i}] = {share[i]:.6g} of an interior request is not its "
                f"largest share of u_scale, {norm[np.flatnonzero(off)[0]]:.6g}")
    return None


SCHEMA = Schema(
    what="whole-space map", format=FORMAT, version=VERSION,
    fields=(
        made_on_section(
            Text("drive", choices=DRIVES),
            Num("length_scale", 0, 1, "m", lo_open=True),
            Text("date", **ISO_DATE),
            dataclasses.replace(TIMING, required=False),
        ),
    ),
    arrays=(
        velocities("requested", ("n", 3), dtype="float64"),
        velocities("performed", ("n", 3), dtype="float64"),
        velocities("spread", ("n", 3), signed=False, dtype="float64"),
        Array("direction", ("n",), -1, len(PATTERNS) - 1, dtype="int64"),
        Array("share", ("n",), 0, 1, dtype="float64"),
        velocities("u_scale", (3,), signed=False, dtype="float64"),
    ),
    minimum={"n": 8},
    checks=(_check_rows,),
)


def whole_space_requests(u_scale: np.ndarray, *, shares: tuple[float, ...] = SHARES,
                         interior: int = DEFAULT_INTERIOR, seed: int = 0
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Requests along the 26 directions at each share, then ``interior`` seeded random ones.

    Returns:
        (requests (n, 3), direction index (n,) with -1 for interior points, share (n,)).
    """
    u_scale = np.asarray(u_scale, float)
    req, dirs, sh = [], [], []
    for k, p in enumerate(PATTERNS):
        for s in shares:
            req.append(s * p * u_scale)
            dirs.append(k)
            sh.append(s)
    rng = np.random.default_rng(seed)
    inner = rng.uniform(-1.0, 1.0, (int(interior), 3))
    for x in inner:
        req.append(x * u_scale)
        dirs.append(-1)
        sh.append(float(np.max(np.abs(x))))
    return np.array(req), np.array(dirs, int), np.array(sh)


def measure_whole_space(built: BuiltModel, inverse: InverseMap, *, drive: str = DEFAULT_DRIVE,
                        shares: tuple[float, ...] = SHARES, interior: int = DEFAULT_INTERIOR,
                        seed: int = 0, timing: Timing | None = None, nthread: int = 0,
                        progress: Callable[[float], None] | None = None,
                        measurer: Callable[..., Measured] = measure) -> WholeSpaceData:
    """Measure the whole space through one drive strategy (see the module docstring).

    Args:
        built: the physics model (the one ``inverse`` was calibrated on).
        inverse: the per-axis inverse map (its limits normalise the requests).
        drive: the strategy the requests go through.
        shares: shares of the box corner along each direction, in (0, 1].
        interior: seeded random requests inside the box.
        seed: their seed.
        timing: measurement timing (default the calibration's).
        nthread: worker threads (0: all cores).
        progress: called with the share done.
        measurer: what measures the drives (see maps.errormap.measure_requests).

    Raises:
        UserError: an unknown drive, shares outside (0, 1], or a negative interior count.
    """
    if not shares or not all(0 < s <= 1 for s in shares):
        raise UserError(f"shares {list(shares)!r} are not accepted; give numbers in (0, 1]")
    if int(interior) != interior or interior < 0:
        raise UserError(f"interior {interior!r} is not accepted; give an integer >= 0")
    plan = planner(inverse, built.preset.robot, drive)
    u_scale = inverse.u_limits
    req, dirs, sh = whole_space_requests(u_scale, shares=tuple(shares), interior=interior,
                                         seed=seed)
    timing = timing or inverse.calibration.timing
    got = measurer(built, [plan.commands(r, saturate=True) for r in req], timing=timing,
                   nthread=nthread, progress=progress)
    prov = dict(made_on(built), drive=plan.strategy.value,
                length_scale=float(built.preset.robot.leg_radius),
                date=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                timing=dataclasses.asdict(timing))
    return WholeSpaceData(req, np.asarray(got.velocity, float), np.asarray(got.repeat, float),
                          dirs, sh, u_scale, prov)


@dataclass(frozen=True)
class FavouredSet:
    """The half-directions along which the physics meets (3) (see :func:`favoured_set`).

    Attributes:
        patterns: sign patterns of the favoured directions, (K, 3) (rows of PATTERNS).
        vectors: their unit vectors in the scaled space v = (u_x, u_y, L u_theta), (K, 3).
        speeds: V_k, the largest favoured |v| along each, (K,), m/s.
        c: c_k at V_k, (K,).
        all_c: c_k at each measured share for all 26 directions, NaN past the first failing
            share, (26, len(shares)); for the figure.
        shares: the measured shares of the box corner, increasing.
        threshold: the threshold c_k had to stay below.
        length_scale: L, m.
    """

    patterns: np.ndarray
    vectors: np.ndarray
    speeds: np.ndarray
    c: np.ndarray
    all_c: np.ndarray
    threshold: float
    length_scale: float
    shares: np.ndarray

    @property
    def kappa(self) -> float:
        """The set's positive spanning constant (<= 0: it does not span)."""
        return spanning_constant(self.vectors)

    def half_directions(self) -> HalfDirections:
        """The set for :class:`controllers.FavouredController` (refused if it does not span).

        Raises:
            UserError: the favoured set does not positively span R^3.
        """
        from controllers import ScenarioError

        try:
            return HalfDirections(self.vectors, self.speeds, name="physics")
        except ScenarioError as exc:
            raise UserError(f"the physics' favoured set ({len(self.vectors)} directions) cannot "
                            f"steer: {exc}") from None


def favoured_set(data: WholeSpaceData, *, threshold: float = FAVOURED_THRESHOLD,
                 margin: float = DEFAULT_MARGIN) -> FavouredSet:
    """The favoured half-directions of a whole-space measurement (module docstring)."""
    sc = scale_vector(data.length_scale)
    pats, vecs, speeds, cs = [], [], [], []
    shares = np.unique(data.share[data.direction >= 0])
    all_c = np.full((len(PATTERNS), len(shares)), np.nan)
    for k, p in enumerate(PATTERNS):
        rows = np.flatnonzero(data.direction == k)
        rows = rows[np.argsort(data.share[rows], kind="stable")]
        if rows.size == 0:
            continue
        v = data.requested[rows] * sc
        e = (np.abs(data.performed[rows] - data.requested[rows]) + data.spread[rows]) * sc
        ratio = np.linalg.norm(e, axis=1) / np.linalg.norm(v, axis=1)
        running = (1 + margin) * np.maximum.accumulate(ratio)
        good = np.cumprod(running < threshold).astype(bool)
        col = np.searchsorted(shares, data.share[rows])
        all_c[k, col] = np.where(np.cumprod(np.r_[True, good[:-1]]).astype(bool), running,
                                 np.nan)
        if not good.any():
            continue
        last = int(np.flatnonzero(good)[-1])
        d = p * data.u_scale * sc
        pats.append(p)
        vecs.append(d / np.linalg.norm(d))
        speeds.append(float(np.linalg.norm(v[last])))
        cs.append(float(running[last]))
    return FavouredSet(np.array(pats).reshape(-1, 3), np.array(vecs).reshape(-1, 3),
                       np.array(speeds), np.array(cs), all_c, float(threshold),
                       data.length_scale, shares)


class WholeSpaceMap:
    """Learned inverse map over the whole space: a target u -> the drive that performs it.

    The forward response F (request -> performed velocity, normalised by U) is fitted to the
    measurement, which is well posed (one performed velocity per request); the request for a
    target u solves F(r) = u by the fixed-point refinement ``r <- r + (u - F(r))`` from r = u
    (FIXED_POINT_STEPS steps; F is near the identity, its measured error a few tens of %).

    Args:
        data: the measurement it is fitted to.
        inverse: the per-axis inverse map under the drive strategy.
        built: the model (its robot for the planner).
        smoothing: the RBF smoothing (default: chosen by leave-one-out among SMOOTHINGS).
    """

    def __init__(self, data: WholeSpaceData, inverse: InverseMap, built: BuiltModel, *,
                 smoothing: float | None = None):
        self.data = data
        self.scale = np.asarray(data.u_scale, float)
        self.planner: DrivePlanner = planner(inverse, built.preset.robot, data.drive)
        # The forward fit, request -> performed; the origin (no drive, no motion) included.
        self._x = np.vstack([np.zeros(3), data.requested / self.scale])
        self._y = np.vstack([np.zeros(3), data.performed / self.scale])
        if smoothing is None:
            smoothing = min(SMOOTHINGS, key=self._loo_cost)
        self.smoothing = float(smoothing)
        self._rbf = self._fit(self._x, self._y, self.smoothing)
        self._hull = Delaunay(self._y)

    @staticmethod
    def _fit(x: np.ndarray, y: np.ndarray, smoothing: float) -> RBFInterpolator:
        """The fit, through ``x[0]``, the origin, exactly (no drive, no motion).

        Smoothing the origin too would let the fit pass beside it (F(0) = 0.15% of U at
        smoothing 0.1, measured), a constant bias on every small request: the whole-space law
        then circled 1.5 um about the goal.
        """
        per_point = np.full(len(x), float(smoothing))
        per_point[0] = 0.0
        return RBFInterpolator(x, y, kernel="thin_plate_spline", degree=1, smoothing=per_point)

    def _loo_cost(self, smoothing: float) -> float:
        """Mean squared leave-one-out error of the forward fit; inf where it is singular."""
        try:
            return float(np.mean(self._loo(smoothing) ** 2))
        except np.linalg.LinAlgError:
            return np.inf

    def _loo(self, smoothing: float) -> np.ndarray:
        """Leave-one-out error of the predicted performed velocity, normalised units, (n,)."""
        err = np.empty(len(self._x) - 1)
        for i in range(1, len(self._x)):  # the origin stays in every fit
            keep = np.arange(len(self._x)) != i
            pred = self._fit(self._x[keep], self._y[keep], smoothing)(self._x[i:i + 1])[0]
            err[i - 1] = float(np.linalg.norm(pred - self._y[i]))
        return err

    def leave_one_out(self) -> np.ndarray:
        """Each measured point's performed velocity predicted without it, relative error, (n,).

        ``|predicted - performed| / |performed|`` in the normalised space.
        """
        size = np.linalg.norm(self._y[1:], axis=1)
        return self._loo(self.smoothing) / np.maximum(size, 1e-12)

    def forward(self, request: np.ndarray) -> np.ndarray:
        """The fitted performed velocity of requests, (n, 3) -> (n, 3)."""
        x = np.atleast_2d(np.asarray(request, float)) / self.scale
        return self._rbf(x) * self.scale

    def reachable(self, u: np.ndarray) -> np.ndarray:
        """Whether each target lies in the measured reachable set, (n,) bool."""
        x = np.atleast_2d(np.asarray(u, float)) / self.scale
        return self._hull.find_simplex(x) >= 0

    def reach(self, u: np.ndarray) -> float:
        """The largest t in [0, 1] with t u reachable (bisection on the hull, 1e-6 relative)."""
        u = np.asarray(u, float).reshape(3)
        if self.reachable(u)[0]:
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.reachable(mid * u)[0] else (lo, mid)
        return lo

    def request_for(self, u: np.ndarray) -> np.ndarray:
        """The request whose fitted performed velocity is u (u reachable), (3,)."""
        target = np.asarray(u, float).reshape(3) / self.scale
        r = target.copy()
        for _ in range(FIXED_POINT_STEPS):
            r = r + (target - self._rbf(r[None])[0])
        return r * self.scale

    def commands(self, u: np.ndarray, *, saturate: bool = False) -> dict[Axis, AxisCommand]:
        """Axis commands that perform the target u (the ClosedLoop's inverse-map interface).

        Args:
            u: [u_x, u_y, u_theta], (3,), m/s, m/s, rad/s.
            saturate: scale an unreachable target down along its ray to the reachable set
                instead of refusing it.

        Raises:
            UserError: u not 3 finite numbers, or (without ``saturate``) outside the reachable
                set.
        """
        u = np.asarray(u, float).reshape(-1)
        if u.shape != (3,) or not np.isfinite(u).all():
            raise UserError(f"requested velocity {u.tolist()!r} is not 3 finite numbers")
        if not np.any(u):
            return self.planner.commands(u)
        t = self.reach(u)
        if t < 1.0:
            if not saturate:
                raise UserError(f"requested velocity {u.tolist()!r} is outside the measured "
                                f"reachable set (at most {t:.3g} of it along this direction); "
                                f"request less")
            u = t * u
        return self.planner.commands(self.request_for(u), saturate=True)


def shipped_favoured_set(built: BuiltModel) -> FavouredSet:
    """The favoured set of the shipped whole-space map of ``built``'s preset.

    Raises:
        UserError: no shipped map for the preset, or one measured on another model.
    """
    path = shipped("whole", built.preset.name)
    if not path.is_file():
        raise UserError(f"directions = 'physics' needs the whole-space map of preset "
                        f"{built.preset.name!r}, and none is shipped ({path.name}); make it with "
                        f"`stickslip calibrate --space whole --preset {built.preset.name}`")
    return favoured_set(WholeSpaceData.load(path, built=built))
