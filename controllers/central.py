"""One central controller for N >= 1 robots: a law per robot on its block of the stacked gradient.

A robot is a team of one. The controller takes the team's configurations ``(m, N, 3)`` (a
:class:`~controllers.navigation.TeamNavigationFunction`) or one robot's poses ``(n, 3)`` (a
:class:`~controllers.navigation.NavigationFunction` or a
:class:`~controllers.transformation.TransformationNavigation`), forms the body-frame gradient of
the potential it descends, and applies the law of :mod:`controllers.laws` to each robot's row
with that robot's limits, ``a`` and hysteresis, as MiCRoN's central controller did. Every
setting (the half-direction set, the saturation, the line search) means the same for one robot
and for a team; the step bound (the transformation's) is one robot's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.directions import HalfDirections, half_directions
from controllers.errors import ScenarioError
from controllers.laws import (
    Argmax,
    Command,
    DirectionTable,
    Saturation,
    axis_scales,
    check_hysteresis,
    direction_table,
    half_direction_law,
    per_robot_limits,
    per_robot_scalar,
    whole_space_law,
)
from controllers.line_search import LineSearch
from controllers.navigation import NavigationFunction, TeamNavigationFunction
from controllers.shaping import Shaping, body_gradient_and_log_phi
from controllers.step_bound import StepBound
from controllers.transformation import TransformationNavigation

AnyNavigation = NavigationFunction | TransformationNavigation | TeamNavigationFunction
"""The functions a controller descends: one robot's (two kinds) or a team's."""


def _is_team(nav: AnyNavigation) -> bool:
    return isinstance(nav, TeamNavigationFunction)


def _tile(x: np.ndarray | float, m: int, team: bool) -> np.ndarray | float:
    """A team's per-robot setting ``(N, ...)`` repeated for ``m`` configurations, ``(m N, ...)``.

    Row ``c N + i`` is robot i of configuration c; one robot's setting is returned as it is.
    """
    if not team:
        return x
    x = np.asarray(x)
    return np.broadcast_to(x, (m,) + x.shape).reshape((m * x.shape[0],) + x.shape[1:])


def _rows(nav: AnyNavigation, q: np.ndarray) -> np.ndarray:
    """``q`` as configurations ``(m, N, 3)``: a team's as given, one robot's as ``(n, 1, 3)``."""
    arr = np.asarray(q, dtype=float)
    if not _is_team(nav):
        return np.atleast_2d(arr)[:, None, :]
    n = nav.n_robots
    if arr.shape == (n, 3):
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (n, 3):
        raise ValueError(f"Q must have shape ({n}, 3) or (m, {n}, 3), got {np.shape(q)}")
    return arr


class _Central:
    """What both laws share: the per-robot settings, the shapes, the gradient, the filters."""

    nav: AnyNavigation
    u_max: np.ndarray
    a: float | np.ndarray
    shaping: Shaping
    step_bound: StepBound | None
    line_search: LineSearch | None

    def _common(self) -> int:
        """Check the shared settings in place; return N."""
        team = _is_team(self.nav)
        n = self.nav.n_robots if team else 1
        limits = per_robot_limits(self.u_max, n)
        a = per_robot_scalar(self.a, n, "a", " (1/m)", low=0.0)
        object.__setattr__(self, "u_max", limits if team else limits[0])
        object.__setattr__(self, "a", a if team else float(a[0]))
        object.__setattr__(self, "shaping", Shaping(self.shaping))
        object.__setattr__(self, "saturation", Saturation(self.saturation))
        if team and self.step_bound is not None:
            raise ScenarioError("a step bound is one robot's (navigation.kind = "
                                "\"transformation\"); a team has none")
        return n

    def _per_robot(self, x: np.ndarray) -> np.ndarray:
        """A setting as one row per robot ``(N, ...)`` (one robot's has no robot axis)."""
        return np.asarray(x) if _is_team(self.nav) else np.asarray(x)[None]

    def _out(self, x: np.ndarray) -> np.ndarray:
        """One row per robot ``(N, ...)`` back in the view's shape."""
        return x if _is_team(self.nav) else x[0]

    def _gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Configurations ``(m, N, 3)``, body gradients ``(m * N, 3)`` and log phi ``(m,)``."""
        qs = _rows(self.nav, q)
        view = qs if _is_team(self.nav) else qs[:, 0]
        g, log_phi = body_gradient_and_log_phi(self.nav, view, self.shaping)
        return qs, g.reshape(-1, 3), log_phi

    def _filtered(self, qs: np.ndarray, u: np.ndarray, g: np.ndarray,
                  log_phi: np.ndarray) -> np.ndarray:
        """Commands ``(m N, 3)`` after the line search and the step bound, in the view's shape.

        The view's shape is ``(m, N, 3)`` for a team, ``(n, 3)`` for one robot.
        """
        shape = qs.shape if _is_team(self.nav) else qs[:, 0].shape
        view, u, g = qs.reshape(shape), u.reshape(shape), g.reshape(shape)
        if self.line_search is not None:  # on the joint step: V is the team's
            u = self.line_search.apply(self.nav, self.shaping, view, u, g, log_phi)
        if self.step_bound is not None:
            u = self.step_bound.apply(view, u)
        return u

    def _codes(self, codes: np.ndarray, qs: np.ndarray) -> np.ndarray:
        return codes.reshape(qs.shape[:2]) if _is_team(self.nav) else codes


@dataclass(frozen=True)
class FavouredController(_Central):
    """Proposition 1: each robot moves along one favoured half-direction at a time.

    With the default six axes: ``u_j = -u_j^max g_j / (a_j + |g_j|)``, other components zero,
    so ``|u_j| < u_j^max`` (Corollary 1). With ``Argmax.PAPER`` every ``a_j = a``; with
    ``Argmax.RATE`` the rotation axis uses ``a_theta = a * L_theta`` so ``a`` is one number in
    1/m whatever the axis. With any positively spanning set ``directions`` (unit d_k of the
    scaled space ``v = (u_x, u_y, L_theta u_theta)``, see :class:`HalfDirections`):
    ``v = -V_k (g~.d_k) / (a + |g~.d_k|) d_k`` over the descent directions ``g~.d_k < 0``,
    ``g~ = (g_x, g_y, g_theta / L_theta)``, k maximising ``|g~.d_k| V_k`` ("rate") or
    ``|g.d_k|`` ("paper", unscaled space); ``|v| < V_k`` (docs/navigation.md, "Any set of
    half-directions"). In a team, robot i applies this to its block ``g_i = R(theta_i)^T
    grad_i V`` of the stacked gradient with its own limits, ``a`` and hysteresis.

    Attributes:
        nav: The navigation function (one robot's, or the team's).
        u_max: Drive limits ``[u_x, u_y, u_theta]`` (m/s, m/s, rad/s), ``(3,)`` for every robot
            or ``(N, 3)`` per robot; with ``directions.speeds`` None each V_k is the largest
            speed along d_k inside this box.
        a: Saturation constant of eq. (5) in 1/m (> 0), one or ``(N,)``; below ``|g| ~ a`` the
            law is linear.
        argmax: Selection rule (one for the team).
        shaping: Potential descended (phi, or -log(1 - phi)).
        hysteresis: h >= 1, one or ``(N,)``. When the previous direction is given to
            :meth:`commands`, the scores of its line (the axis, both senses; for a general set
            d_k and -d_k) are multiplied by h before the argmax, so the law keeps a line until
            another one is h times better. h = 1 is the paper's law. The proof of Proposition
            1 carries over with the chosen axis only satisfying h |g_j| w_j >= |g_i| w_i: the
            bound becomes V' <= -u_j |g_j| / (a + |g_j|) * |g_j| (1 - h sum_i c_ij), so (4)
            tightens to sum_i c_ij < 1 / h. A drive whose axis changes cost a start-up
            transient (the physics model's: the body accelerates at most mu*g) needs h > 1 not
            to chatter.
        directions: The favoured set: ``"axes"`` (eq. (5)), a :class:`HalfDirections`, or a
            list of 3-vectors (one for the team). Direction codes (:meth:`commands`) are 0 x,
            1 y, 2 theta for "axes" and the index k into the set otherwise.
        saturation: :attr:`Saturation.CLIP` for the hard clip; otherwise eq. (5)'s
            ``x / (a + x)`` (its own, ``OWN``, and ``RATIONAL``).
        step_bound: None (the paper's law), or (one robot) a
            :class:`~controllers.step_bound.StepBound` that scales each command down where one
            period could reach an obstacle.
        line_search: None (the paper's law), or a :class:`~controllers.line_search.LineSearch`
            that shortens a held command whose step would not lower V (Armijo; for a team one
            factor for all robots, so each keeps its direction).
        table: The set resolved for each robot's limits (:class:`DirectionTable`; a team's
            ``u_max``, ``a`` and ``weight`` have a leading robot axis).
    """

    nav: AnyNavigation
    u_max: np.ndarray
    a: float | np.ndarray = 1.0
    argmax: Argmax = Argmax.RATE
    shaping: Shaping = Shaping.NONE
    hysteresis: float | np.ndarray = 1.0
    directions: HalfDirections | str | list = "axes"
    saturation: Saturation = Saturation.OWN
    step_bound: StepBound | None = None
    line_search: LineSearch | None = None
    table: DirectionTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self._common()
        object.__setattr__(self, "argmax", Argmax(self.argmax))
        h = np.asarray(self.hysteresis, dtype=float).reshape(-1)
        h = np.repeat(h, n) if h.shape == (1,) else h
        if h.shape != (n,):
            raise ScenarioError(f"hysteresis must be one number or {n}, got {h.tolist()}")
        for i, v in enumerate(h):
            try:
                check_hysteresis(v)
            except ScenarioError as err:
                raise ScenarioError(f"robots[{i}].{err}" if n > 1 else str(err)) from None
        object.__setattr__(self, "hysteresis", h if _is_team(self.nav) else float(h[0]))
        object.__setattr__(self, "directions", half_directions(self.directions))
        scales = axis_scales(self.nav, self.argmax)
        limits, a = self._per_robot(self.u_max), self._per_robot(self.a)
        tables = [direction_table(self.directions, limits[i], a[i], scales[i],
                                  rate=self.argmax is Argmax.RATE) for i in range(n)]
        table = tables[0] if not _is_team(self.nav) else DirectionTable(
            tables[0].normals, *(np.stack([getattr(t, f) for t in tables])
                                 for f in ("u_max", "a", "weight")))
        object.__setattr__(self, "table", table)

    @property
    def a_vec(self) -> np.ndarray:
        """Per-axis saturation constants ``(3,)``, or ``(N, 3)`` (1/m, 1/m, 1/rad)."""
        scales = axis_scales(self.nav, self.argmax)
        return self._out(self._per_robot(self.a)[:, None] * scales)

    def goal_rates(self) -> np.ndarray:
        """Linear decay rates ``lambda_i`` (1/s) of each axis near the goal, ``(3,)``/``(N, 3)``.

        These are the axis set's (eq. (5)); another set's law is not diagonal near the goal.
        """
        return self.u_max * self.nav.goal_hessian() / self.a_vec

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law: body velocities and direction codes, in the view's shape.

        One robot: poses ``(n, 3)`` give ``(n, 3)`` and ``(n,)``; a team: ``(m, N, 3)`` give
        ``(m, N, 3)`` and ``(m, N)``. Codes are the axes (0 x, 1 y, 2 theta) for the "axes"
        set, else the index k into ``directions``. ``previous`` are the codes returned last
        time (-1 or None: no preference); with ``hysteresis`` > 1 their line is kept unless
        another scores h times higher. At a critical point (g = 0) u = 0 and the code is 0.
        """
        qs, g, log_phi = self._gradient(q)
        m = len(qs)
        t, d, team = self.table, self.directions, _is_team(self.nav)
        prev = None if previous is None else d.indices(
            np.broadcast_to(previous, qs.shape[:2] if team else (m,)).reshape(-1))
        u, k = half_direction_law(
            g, t.normals, _tile(t.u_max, m, team), _tile(t.a, m, team),
            _tile(t.weight, m, team), lines=d.lines,
            hysteresis=_tile(self.hysteresis, m, team), previous=prev,
            clip=self.saturation is Saturation.CLIP)
        return self._filtered(qs, u, g, log_phi), self._codes(d.codes(k), qs)

    def __call__(self, q: np.ndarray) -> Command:
        """The command for one pose ``(3,)`` (m, m, rad) of one robot."""
        u, j = self.commands(q)
        return Command(u[0], int(j[0]))


@dataclass(frozen=True)
class WholeSpaceController(_Central):
    """Baseline: each robot ``u_i = -G_i g_i``, scaled down uniformly to its drive limits.

    The gain ``G_i = u_i^max / a_i`` (``a_i`` as in :attr:`FavouredController.a_vec` with
    ``Argmax.RATE``) makes the baseline match the favoured law's gain in its linear region, so
    the two differ only by actuating one axis or all. Saturation multiplies the whole vector by
    ``min(1, min_i u_i^max / |u_i|)``, which keeps its direction; in a team each robot is scaled
    on its own (a positive factor per robot), so every robot's term of ``dV/dt`` stays
    non-positive.

    Attributes:
        nav: The navigation function (one robot's, or the team's).
        u_max: Drive limits ``(3,)`` or ``(N, 3)`` (m/s, m/s, rad/s).
        a: Gain constant in 1/m (> 0), one or ``(N,)``.
        shaping: Potential descended (phi, or -log(1 - phi)).
        saturation: :attr:`Saturation.RATIONAL` for eq. (5)'s shape on the whole vector;
            otherwise the hard clip alone (its own, ``OWN``, and ``CLIP``).
        step_bound: As :attr:`FavouredController.step_bound`.
        line_search: As :attr:`FavouredController.line_search`.
    """

    nav: AnyNavigation
    u_max: np.ndarray
    a: float | np.ndarray = 1.0
    shaping: Shaping = Shaping.NONE
    saturation: Saturation = Saturation.OWN
    step_bound: StepBound | None = None
    line_search: LineSearch | None = None

    def __post_init__(self) -> None:
        self._common()

    @property
    def gain(self) -> np.ndarray:
        """``G`` of the law, ``(3,)`` or ``(N, 3)`` (m^2/s, m^2/s, rad^2/s)."""
        scales = axis_scales(self.nav, Argmax.RATE)
        return self._out(self._per_robot(self.u_max) / (self._per_robot(self.a)[:, None]
                                                           * scales))

    def goal_rates(self) -> np.ndarray:
        """Linear decay rates ``lambda_i`` (1/s) of each axis near the goal, ``(3,)``/``(N, 3)``."""
        return self.gain * self.nav.goal_hessian()

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law: velocities and ``-1`` codes in the view's shape (as the favoured law's).

        ``previous`` is accepted for the :class:`~controllers.laws.Controller` interface and not
        used.
        """
        qs, g, log_phi = self._gradient(q)
        m = len(qs)
        team = _is_team(self.nav)
        scales = axis_scales(self.nav, Argmax.RATE)
        gain, limits = _tile(self.gain, m, team), _tile(self.u_max, m, team)
        a, scale = _tile(self.a, m, team), _tile(scales, m, team) if team else scales[0]
        rational = (a, scale) if self.saturation is Saturation.RATIONAL else None
        u = whole_space_law(g, gain, limits, rational=rational)
        return self._filtered(qs, u, g, log_phi), self._codes(np.full(len(g), -1), qs)

    def __call__(self, q: np.ndarray) -> Command:
        """The command for one pose ``(3,)`` (m, m, rad) of one robot."""
        u, _ = self.commands(q)
        return Command(u[0], None)
