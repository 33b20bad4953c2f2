"""The one-robot k check: the plane theta = theta_goal on a grid, then Newton descents."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.errors import ScenarioError
from controllers.navigation import NavigationFunction


@dataclass(frozen=True)
class KCheck:
    """What the search for spurious local minima of phi found.

    Attributes:
        k: The exponent checked (the last one tried, for :func:`choose_k`).
        ok: True when no local minimum but the goal was found.
        n_samples: Free grid points evaluated.
        spacing_m: Grid spacing (m).
        n_candidates: Grid points lower than their 8 neighbours, the goal's cell excluded.
        spurious_minima: Confirmed local minima ``(x, y)`` (m) other than the goal.
        tried: Every k tried, in order (``(k,)`` for :func:`check_k`).
    """

    k: float
    ok: bool
    n_samples: int
    spacing_m: float
    n_candidates: int
    spurious_minima: tuple[tuple[float, float], ...]
    tried: tuple[float, ...] = field(default=())


@dataclass(frozen=True)
class PlaneGrid:
    """The free plane ``theta = theta_goal`` on a grid, with the k-free parts of log phi.

    Attributes:
        xs, ys: Grid coordinates (m), ``(resolution,)`` each.
        spacing_m: Grid spacing (m).
        free: Free grid points ``(resolution, resolution)``.
        lg, lb: ``log gamma`` and ``log beta`` there (flattened, ``x`` major).
        near_goal: Grid points within 1.5 cells of the goal.
    """

    xs: np.ndarray
    ys: np.ndarray
    spacing_m: float
    free: np.ndarray
    lg: np.ndarray
    lb: np.ndarray
    near_goal: np.ndarray


def plane_grid(nav: NavigationFunction, resolution: int = 301) -> PlaneGrid:
    """Sample the plane ``theta = theta_goal`` of the free workspace's bounding square.

    One evaluation of every obstacle term per grid point, ``resolution^2 (m + 1)`` terms for m
    obstacles (in chunks, so memory stays bounded); every k is then ``resolution^2`` operations.
    """
    world = nav.world
    c0 = np.asarray(world.workspace.center, dtype=float)
    rho = world.free_radius
    xs = np.linspace(c0[0] - rho, c0[0] + rho, resolution)
    ys = np.linspace(c0[1] - rho, c0[1] + rho, resolution)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    q = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, nav.goal[2])], axis=1)
    lg, lb, free = nav.log_parts(q)
    h = float(xs[1] - xs[0])
    near = np.hypot(gx - nav.goal[0], gy - nav.goal[1]) <= 1.5 * h
    return PlaneGrid(xs, ys, h, free.reshape(gx.shape), lg, lb, near)


def ratio_terms(nav: NavigationFunction, p: np.ndarray
                ) -> tuple[float, np.ndarray, np.ndarray, float, float]:
    """``L = k log gamma - log beta`` in the plane ``theta = theta_goal``, with its derivatives.

    ``phi^k = gamma^k / (gamma^k + beta) = r / (1 + r)`` with ``r = gamma^k / beta`` is an
    increasing function of ``L = log r``, exactly: phi and L have the same critical points, the
    same minima and the same order of values in the free set (away from the goal, where L is
    -inf). Unlike phi, L has no plateau: its gradient ``k grad(log gamma) - sum_i grad(log
    beta_i)`` is a sum of terms of size ``k / |p - g|`` and ``1 / distance to obstacle i``, which
    neither underflows nor rounds to 0 where phi rounds to 1.

    Args:
        nav: The function (its k is used).
        p: Position ``(2,)`` (m), free.

    Returns:
        ``(L, grad L, Hessian of L, gradient scale, Hessian scale)``, in the normalised
        coordinates ``p~ = (p - c_0) / rho``. The scales are the sums of the absolute sizes of
        the terms: rounding leaves ``|grad L|`` at about ``eps`` times the first and the
        Hessian's eigenvalues within ``eps`` times the second.
    """
    world = nav.world
    rho = world.free_radius
    c0 = np.asarray(world.workspace.center, dtype=float)
    x = (np.asarray(p, float) - c0) / rho
    dg = x - (nav.goal[:2] - c0) / rho
    gamma = float(dg @ dg)
    eye = np.eye(2)
    grad = nav.k * 2 * dg / gamma
    hess = nav.k * (2 * eye / gamma - 4 * np.outer(dg, dg) / gamma**2)
    gscale = float(np.abs(grad).sum())
    hscale = float(np.abs(hess).sum())
    cs = (world.centers - c0) / rho
    rs = world.inflated_radii / rho
    diffs = np.concatenate([x[None], x - cs])  # boundary, then obstacles
    signs = np.concatenate([[-1.0], np.ones(len(cs))])
    betas = signs * np.sum(diffs**2, axis=1) + np.concatenate([[1.0], -(rs**2)])
    value = nav.k * math.log(gamma) - float(np.sum(np.log(betas)))
    gb = 2 * signs[:, None] * diffs  # grad beta_i, (m + 1, 2)
    gi = gb / betas[:, None]
    hi = (2 * signs / betas)[:, None, None] * eye - gi[:, :, None] * gi[:, None, :]
    grad = grad - gi.sum(axis=0)  # minus the gradients and Hessians of log beta_i
    hess = hess - hi.sum(axis=0)
    gscale += float(np.abs(gi).sum())
    hscale += float(np.abs(hi).sum())
    return value, grad, hess, gscale, hscale


CRITICAL_RTOL = 1e-9
"""A point is critical when ``|grad L|`` is below this times the gradient scale of
:func:`ratio_terms` (rounding alone leaves about 1e-16 times it; Newton's method, quadratic near a
nondegenerate critical point, gets there in a few steps from 1e-9)."""


def grid_candidates(nav: NavigationFunction, g: PlaneGrid) -> np.ndarray:
    """Grid points ``(c, 2)`` (indices into ``g.xs``, ``g.ys``) below their 8 neighbours in L.

    The goal's cell excluded; these are what :func:`check_k` descends from.
    """
    n = len(g.xs)
    with np.errstate(invalid="ignore"):
        lv = np.where(g.free.ravel(), nav.k * g.lg - g.lb, np.inf).reshape(g.free.shape)
    padded = np.pad(lv, 1, constant_values=np.inf)
    is_min = g.free.copy()
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                nb = padded[1 + dx : 1 + dx + n, 1 + dy : 1 + dy + n]
                is_min &= lv < nb
    return np.argwhere(is_min & ~g.near_goal)


def descend_ratio(nav: NavigationFunction, p0: np.ndarray, *, max_steps: int = 500
                  ) -> tuple[np.ndarray, str]:
    """Descend L (:func:`ratio_terms`) from ``p0`` to a critical point or the goal.

    Damped Newton where the Hessian is positive definite, steepest descent elsewhere; each step
    at most 5 % of rho and halved until L decreases and the point stays free (L is +inf on the
    boundary of the free set, so the descent never leaves it).

    Returns:
        The end point (m) and why it stopped: ``"goal"`` (within 1e-6 rho of it), ``"minimum"``
        (critical, Hessian positive definite beyond rounding), ``"saddle"`` (critical, not) or
        ``"stalled"`` (no decrease found, or ``max_steps`` used).
    """
    world = nav.world
    rho = world.free_radius
    c0 = np.asarray(world.workspace.center, dtype=float)
    goal = (nav.goal[:2] - c0) / rho
    x = (np.asarray(p0, float) - c0) / rho

    def at(z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, float, float]:
        return ratio_terms(nav, c0 + rho * z)

    value, grad, hess, gscale, hscale = at(x)
    for _ in range(max_steps):
        if np.linalg.norm(x - goal) <= 1e-6:
            return c0 + rho * x, "goal"
        if np.linalg.norm(grad) <= CRITICAL_RTOL * gscale:
            low = float(np.linalg.eigvalsh(hess)[0])
            kind = "minimum" if low > 1e-9 * hscale else "saddle"
            return c0 + rho * x, kind
        eig = np.linalg.eigvalsh(hess)
        d = -np.linalg.solve(hess, grad) if eig[0] > 0 else -grad / np.linalg.norm(grad) * 0.05
        if np.linalg.norm(d) > 0.05:
            d *= 0.05 / np.linalg.norm(d)
        for _ in range(60):
            trial = x + d
            if bool(world.is_free(c0 + rho * trial)):
                tv = at(trial)
                if tv[0] < value or np.linalg.norm(tv[1]) < np.linalg.norm(grad) * 0.5 \
                        and tv[0] <= value + 1e-12 * abs(value):
                    break
            d *= 0.5
        else:
            return c0 + rho * x, "stalled"
        x = trial
        value, grad, hess, gscale, hscale = tv
    return c0 + rho * x, "stalled"


def check_k(nav: NavigationFunction, *, resolution: int = 301,
            grid: PlaneGrid | None = None) -> KCheck:
    """Look for local minima of phi other than the goal on a dense grid of free space.

    Every critical point has ``sin(theta - theta_goal) = 0`` because phi increases with gamma and
    gamma with ``1 - cos``; at ``theta_goal + pi`` phi is at a maximum in theta, so no minimum is
    there. Local minima can thus only lie in the plane ``theta = theta_goal``, which is sampled on
    a ``resolution x resolution`` grid. The grid is compared in ``L = k log gamma - log beta``
    (an increasing function of phi, :func:`ratio_terms`, with no plateau where phi rounds to 1).
    A grid point below its 8 neighbours (the goal's cell excluded) is a candidate; L is descended
    from it (:func:`descend_ratio`), and it counts as spurious only if the descent ends at a
    critical point whose Hessian is positive definite, more than two grid cells from the goal.

    Cost: one evaluation of the ``m + 1`` factors of beta at ``resolution^2`` points (shared by
    every k when ``grid`` is given, see :func:`plane_grid`), then a descent per candidate
    (``O(m)`` per step, a few to tens of steps).

    Args:
        nav: The navigation function to check.
        resolution: Grid points per side over the free workspace's bounding square.
        grid: A :func:`plane_grid` of ``nav``'s world and goal to reuse (any k).

    Returns:
        The finding as a :class:`KCheck`.
    """
    g = grid if grid is not None else plane_grid(nav, resolution)
    xs, ys, h, free = g.xs, g.ys, g.spacing_m, g.free
    cand = grid_candidates(nav, g)
    spurious: list[tuple[float, float]] = []
    for i, j in cand:
        p, why = descend_ratio(nav, np.array([xs[i], ys[j]]))
        if why == "minimum" and np.hypot(*(p - nav.goal[:2])) > 2 * h:
            # Two grid candidates in one basin descend to the same minimum: keep it once.
            if all(np.hypot(p[0] - a, p[1] - b) > h for a, b in spurious):
                spurious.append((float(p[0]), float(p[1])))
    return KCheck(
        k=float(nav.k),
        ok=not spurious,
        n_samples=int(free.sum()),
        spacing_m=h,
        n_candidates=len(cand),
        spurious_minima=tuple(spurious),
        tried=(float(nav.k),),
    )


def choose_k(
    nav: NavigationFunction, *, k_max: float = 50.0, step: float = 1.0, resolution: int = 301
) -> tuple[NavigationFunction, KCheck]:
    """Validate ``nav.k`` and raise it by ``step`` until :func:`check_k` passes.

    The grid is sampled once (:func:`plane_grid`) and every k is checked on it.

    Returns:
        The navigation function with the first passing k, and the check (``tried`` lists every k).

    Raises:
        ScenarioError: No k up to ``k_max`` passes.
    """
    tried: list[float] = []
    k = float(nav.k)
    grid = plane_grid(nav, resolution)
    while k <= k_max:
        result = check_k(nav.with_k(k), grid=grid)
        tried.append(k)
        if result.ok:
            return nav.with_k(k), KCheck(**{**result.__dict__, "tried": tuple(tried)})
        k += step
    raise ScenarioError(
        f"navigation.k: no k in [{nav.k}, {k_max}] removes the spurious local minima "
        f"(last found at {list(result.spurious_minima)}); enlarge the gaps between obstacles"
    )
