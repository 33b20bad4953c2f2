"""Checked before moving: the k of a run's navigation function, refused or picked, and its verdict.

Every run (``stickslip navigate`` on both models, one robot or a team, the Gymnasium environment,
the study) asks its scenario for :meth:`~controllers.Scenario.checked_navigation`, which comes
here. A Rimon-Koditschek function is searched for spurious local minima before anything moves:
one robot by :func:`~controllers.check_k` (a grid of the plane ``theta = theta_goal``, where every
minimum lies), a team by :func:`~controllers.check_k_multi` with the run's own start (random
descents in the 2N positions; the start's own descent must reach the goal, not a minimum and not
a saddle it stalls at). A given k that fails is refused in one line naming the smallest k of
:data:`K_LADDER` that passes; ``k = "auto"`` (the default) takes that k. The navigation
transformation (``kind = "transformation"``) has no k and no spurious minimum by construction;
it is not searched.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.errors import ScenarioError
from controllers.grid_check import check_k, plane_grid
from controllers.navigation import NavigationFunction, TeamNavigationFunction
from controllers.team_check import check_k_multi

AUTO = "auto"
"""``[navigation] k = "auto"``: the smallest k of :data:`K_LADDER` that passes the check."""

K_LADDER = (*range(1, 13), 14, 16, 20, 24, 28, 32, 40, 50)
"""The k tried, in order, by ``"auto"`` and for the k a refusal names.

Integers to 12 (every k the shipped scenarios use, 3-8), then coarser: each k of a team's check
costs 0.2-1.7 s (random descents), and a larger k is harmless with the ``-log(1 - phi)``
shaping (the request floor does not fall with k, docs/navigation.md "Every k moves")."""

SLOW_REQUEST = 0.01
"""A start where a law requests less than this fraction of u_max is reported before the run."""

# The largest k a run can use, derived twice; the smaller bound wins (measured: benchmarks/
# k_bound.py, docs/navigation.md "The largest k").
#
# 1. The sampled law must not step over the obstacles' barrier. In the normalised lengths of
#    phi (p~ = p / rho, rho the free radius), near an obstacle's inflated rim at depth d,
#    beta_i ~ 2 r~_i d, and along its outward normal grad phi = (1 - s) phi [grad(gamma) / gamma
#    - grad(log beta) / k] pushes out by (phi / k) / d and pulls in by at most
#    (phi / gamma) 2 sqrt(gamma) (|p~ - g~| <= sqrt(gamma)). The law is repelled only inside
#    d < sqrt(gamma) / (2 k): a layer rho sqrt(gamma) / (2 k) deep in metres, and a law sampled
#    every dt moves up to s = max(u_max_x, u_max_y) dt in one period, so it steps over a layer
#    shallower than s into the obstacle. At gamma = 1 (a pose one free radius from its goal) the
#    layer is at least one step deep while k <= rho / (2 s). Measured on short.toml (rho = 48 mm,
#    s = 0.1 mm: bound 240): no collision at k = 256, a collision at k = 512 and above (both
#    shapings), so the bound is within a factor 2 of the first failure and below it.
# 2. Float64 must resolve the gradient: its factor 1 - s = beta / (gamma^k + beta) is exactly 0
#    once beta gamma^-k < 2^-1074, and the law cannot move there. A free pose is at most 2 rho
#    from its goal, so gamma <= G = sum_i (4 + 4 (L_i / rho)^2) over the robots; with beta >= 2^-74
#    (a pose farther than ~1e-22 of rho from every rim) the factor is resolved everywhere while
#    k log2(G) <= 1000, i.e. k <= 1000 / log2(G): 479 for one robot with L = its radius
#    (short.toml), 269 for the three of swap3 (measured: they never move at k = 500).
STEP_LAYER = 0.5
"""The barrier bound is ``k <= STEP_LAYER * rho / s`` (reasoning above)."""
FLOAT_BITS = 1000.0
"""The float bound is ``k <= FLOAT_BITS / log2(G)`` (reasoning above)."""


def _bounds(free_radius: float, lengths: Any, u_max: Any, dt: float
            ) -> tuple[float, float, float]:
    """``(barrier bound, float bound, step s)`` of the two bounds above."""
    step = float(max(u_max[0], u_max[1])) * float(dt)
    gamma_max = float(np.sum(4.0 + 4.0 * (np.asarray(lengths, float) / free_radius) ** 2))
    return STEP_LAYER * free_radius / step, FLOAT_BITS / float(np.log2(gamma_max)), step


def k_max(free_radius: float, lengths: Any, u_max: Any, dt: float) -> float:
    """The largest k a run's law can move with (see the two bounds above).

    Args:
        free_radius: rho, the free workspace radius phi normalises by (m).
        lengths: Each robot's heading length L_i (m), ``(N,)``.
        u_max: The law's limits ``(3,)`` (m/s, m/s, rad/s).
        dt: The control period (s).
    """
    barrier, floats, _ = _bounds(free_radius, lengths, u_max, dt)
    return max(1.0, min(barrier, floats))


def check_k_bound(k: float | str, free_radius: float, lengths: Any, u_max: Any,
                  dt: float) -> None:
    """Refuse a given k above :func:`k_max` in one line (``"auto"`` passes); same arguments.

    Raises:
        ScenarioError: naming the value, the accepted range and the bound that set it.
    """
    bound = k_max(free_radius, lengths, u_max, dt)
    if k == AUTO or float(k) <= bound:
        return
    barrier, floats, step = _bounds(free_radius, lengths, u_max, dt)
    why = (f"the law steps up to {step * 1e3:.3g} mm a period (u_max dt) and the obstacles' "
           f"barrier, {free_radius * 1e3:.3g} mm / (2 k) deep, is thinner above it"
           if barrier <= floats else "above it float64 cannot resolve the gradient far from "
                                     "the goal")
    raise ScenarioError(f"navigation.k = {float(k):g} is too large for this scenario: give "
                        f"1 <= k <= {bound:.4g} or k = \"auto\" ({why}; docs/navigation.md "
                        f"\"The largest k\")")


@dataclass(frozen=True)
class NavigationCheck:
    """What was checked before the run, and with which function it runs.

    Attributes:
        kind: ``"rimon-koditschek"`` or ``"transformation"``.
        k: The exponent the run uses (None for the transformation).
        k_source: ``"given"`` (the scenario's k, checked), ``"auto"`` (picked) or ``"none"``.
        ok: The check passed (a refused k never gets here).
        method: ``"grid"`` (check_k), ``"descents"`` (check_k_multi with the start) or
            ``"construction"`` (the transformation: no search).
        tried: Every k checked, in order.
        spurious_minima: Those found at the last k tried (none when ok).
        start_converged: Whether the descent from the run's start reached the goal (teams).
        start_request: Per law, each robot's largest ``|u_i| / u_i^max`` at its start.
        seconds: Wall time of the check (s).
    """

    kind: str
    k: float | None
    k_source: str
    ok: bool
    method: str
    tried: tuple[float, ...] = ()
    spurious_minima: tuple[Any, ...] = ()
    start_converged: bool | None = None
    start_request: dict[str, tuple[float, ...]] = field(default_factory=dict)
    seconds: float = 0.0

    def slow_starts(self, law: str) -> list[int]:
        """The robots whose request under ``law`` is below :data:`SLOW_REQUEST` at the start."""
        return [i for i, f in enumerate(self.start_request.get(law, ())) if f < SLOW_REQUEST]

    def notice(self, law: str) -> str | None:
        """One line for a start where ``law`` requests under 1 % of u_max (else None)."""
        slow = self.slow_starts(law)
        if not slow:
            return None
        fr = self.start_request[law]
        who = "the start" if len(fr) == 1 else "robots " + ", ".join(map(str, slow))
        worst = min(fr[i] for i in slow)
        return (f"note: at {who} the {law} law requests {worst:.2g} of u_max (< "
                f"{SLOW_REQUEST:g}); the robot will hardly move there (controller.shaping = "
                f"\"log\" undoes phi's flatness, docs/navigation.md)")

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the k used and the check's verdict."""
        return {
            "kind": self.kind, "k": self.k, "k_source": self.k_source, "check_ok": self.ok,
            "check_method": self.method, "k_tried": list(self.tried),
            "spurious_minima": [np.asarray(p).tolist() for p in self.spurious_minima],
            "start_converged": self.start_converged,
            "start_request_fraction": {k: list(v) for k, v in self.start_request.items()},
            "check_seconds": self.seconds,
        }


def _fails(nav: NavigationFunction | TeamNavigationFunction, start: np.ndarray,
           grid: Any) -> tuple[bool, Any, bool | None]:
    """``(ok, spurious minima, start converged)`` of one k."""
    if isinstance(nav, TeamNavigationFunction):
        c = check_k_multi(nav, starts=start[None])
        conv = bool(c.starts_converged[0])
        return c.ok and conv, c.spurious_minima, conv
    c = check_k(nav, grid=grid)
    return c.ok, c.spurious_minima, None


def _where(minima: tuple[Any, ...]) -> str:
    """The first minima found, in mm, for a one-line message."""
    shown = [np.round(np.asarray(p) * 1e3, 1).tolist() for p in minima[:3]]
    more = f" and {len(minima) - 3} more" if len(minima) > 3 else ""
    return f"{shown}{more} mm"


def resolve_k(nav: NavigationFunction | TeamNavigationFunction, k_setting: float | str,
              start: np.ndarray, bound: float = math.inf
              ) -> tuple[NavigationFunction | TeamNavigationFunction, NavigationCheck]:
    """Check a Rimon-Koditschek function's k, or pick it (``"auto"``), before a run.

    Args:
        nav: The function (its k is replaced by the one checked).
        k_setting: ``[navigation] k``: a number >= 1 or ``"auto"``.
        start: The run's start, ``(3,)`` or a team's ``(N, 3)``.
        bound: The largest k the run can use (:func:`k_max`); the ladder stops below it.

    Returns:
        The function with the k the run uses, and the verdict (``start_request`` empty).

    Raises:
        ScenarioError: A given k leaves a spurious minimum (or, for a team, the start's descent
            stalls); the line names the smallest k of :data:`K_LADDER` that passes. Or no k of
            the ladder passes.
    """
    t0 = time.perf_counter()
    team = isinstance(nav, TeamNavigationFunction)
    grid = None if team else plane_grid(nav)
    method = "descents" if team else "grid"
    tried: list[float] = []
    if k_setting != AUTO:
        k = float(k_setting)
        ok, minima, conv = _fails(nav.with_k(k), start, grid)
        tried.append(k)
        if ok:
            return nav.with_k(k), NavigationCheck(
                "rimon-koditschek", k, "given", True, method, tuple(tried), (), conv,
                seconds=time.perf_counter() - t0)
        why = (f"leaves {len(minima)} spurious local minima of phi (at {_where(minima)})"
               if minima else "lets the descent from the start stall at a saddle")
        check = "controllers.check_k_multi with the run's start" if team else \
            "controllers.check_k"
        passing = _first_passing(nav, start, grid, tried, bound)
        if passing is None:
            raise ScenarioError(f"navigation.k = {k:g} {why} ({check}), and no k up to "
                                f"{_top(bound):g} passes; give the robots more room")
        raise ScenarioError(f"navigation.k = {k:g} {why} ({check}); the smallest k that "
                            f"passes is {passing:g}: give k = {passing:g} or k = \"auto\"")
    passing = _first_passing(nav, start, grid, tried, bound)
    if passing is None:
        raise ScenarioError(f"navigation.k = \"auto\": no k up to {_top(bound):g} passes the "
                            f"check; give the robots more room")
    conv = True if team else None
    return nav.with_k(passing), NavigationCheck(
        "rimon-koditschek", passing, AUTO, True, method, tuple(tried), (), conv,
        seconds=time.perf_counter() - t0)


def _top(bound: float) -> float:
    """The largest k of :data:`K_LADDER` within ``bound``."""
    return max((float(k) for k in K_LADDER if k <= bound), default=1.0)


def _first_passing(nav: NavigationFunction | TeamNavigationFunction, start: np.ndarray,
                   grid: Any, tried: list[float], bound: float) -> float | None:
    """The smallest k of :data:`K_LADDER` within ``bound`` that passes (appended to ``tried``)."""
    for k in K_LADDER:
        if k > bound:
            break
        if float(k) in tried:
            continue
        tried.append(float(k))
        if _fails(nav.with_k(float(k)), start, grid)[0]:
            return float(k)
    return None


def start_requests(laws: dict[str, Callable[[], Any]], start: np.ndarray,
                   u_max: np.ndarray) -> dict[str, tuple[float, ...]]:
    """Each law's largest ``|u_i| / u_i^max`` per robot at the start.

    Args:
        laws: Law name -> a function making the law (one robot: ``commands((1, 3))``; a team:
            ``commands((1, N, 3))``).
        start: ``(3,)`` or ``(N, 3)``.
        u_max: ``(3,)`` (m/s, m/s, rad/s).
    """
    out: dict[str, tuple[float, ...]] = {}
    q = np.asarray(start, float)[None]
    for name, make in laws.items():
        u, _ = make().commands(q)
        frac = np.abs(np.asarray(u)[0]) / np.asarray(u_max, float)
        out[name] = tuple(float(v) for v in np.atleast_2d(frac).max(axis=-1))
    return out
