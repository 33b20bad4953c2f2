"""The team's k check: random descents of the central function in the 2N robot positions.

The function is :class:`~controllers.navigation.TeamNavigationFunction` (the one kernel of
:mod:`controllers.navigation`); a grid of a 2N-dimensional space is out of reach, so this check
descends from random free configurations instead of :mod:`controllers.grid_check`'s grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from controllers.errors import ScenarioError
from controllers.navigation import TeamNavigationFunction

Configuration = tuple[tuple[float, float], ...]
"""Robot positions ``((x_1, y_1), ..., (x_N, y_N))`` (m)."""


@dataclass(frozen=True)
class MultiKCheck:
    """What the search for spurious local minima of the multi-robot phi found.

    Attributes:
        k: The exponent checked (the last one tried, for :func:`choose_k_multi`).
        ok: True when every descent ended at the goal or at a saddle, none at another minimum.
        n_samples: Random free configurations descended from.
        n_converged: Descents that reached the goal.
        spurious_minima: Confirmed local minima other than the goal.
        saddles: Critical points with a negative Hessian direction where descents stalled.
        tried: Every k tried, in order.
        starts_converged: For each of the ``starts`` passed (a run's own start), whether its
            descent reached the goal (after the polish).
    """

    k: float
    ok: bool
    n_samples: int
    n_converged: int
    spurious_minima: tuple[Configuration, ...]
    saddles: tuple[Configuration, ...]
    tried: tuple[float, ...] = field(default=())
    starts_converged: tuple[bool, ...] = field(default=())


def _as_config(x: np.ndarray) -> Configuration:
    return tuple((float(a), float(b)) for a, b in x.reshape(-1, 2))


def check_k_multi(
    nav: TeamNavigationFunction,
    *,
    samples: int = 512,
    iterations: int = 1500,
    seed: int = 0,
    starts: np.ndarray | None = None,
) -> MultiKCheck:
    """Look for local minima of the multi-robot phi other than the goal, from random starts.

    As for one robot, phi increases with gamma and gamma with each ``sin^2(dtheta_i / 2)``, so
    every local minimum has ``theta_i = theta_gi``: the search is in the 2N positions. A grid of
    a 2N-dimensional space is out of reach, so instead ``samples`` uniform free configurations
    (every gap > 0.5 % of rho) descend log phi together (normalised gradient steps, each halved
    when it would not lower log phi and grown by 1.2 when it does). Descents that end within
    1e-3 rho of the goal converged. The rest are polished by L-BFGS in normalised units; a
    polished point more than 1e-2 rho from the goal is a spurious minimum if the Hessian of
    log phi there (central differences of the analytic gradient) is positive definite, and a
    saddle otherwise (descents that stall within 1e-2 rho of one already polished share its
    verdict). Gradient descent reaches a saddle only from a set of measure zero, so saddles show
    up only as slow descents; they are reported, they do not fail the check.

    The check is a random search: a minimum whose basin holds a fraction p of the free
    configurations is missed with probability (1 - p)^samples (p = 1 % at 512 samples: 0.6 %).
    Passing a run's own start in ``starts`` checks where that run goes first.

    Args:
        nav: The multi-robot navigation function.
        samples: Number of random starts.
        iterations: Descent steps before the polish.
        seed: Seed of the starts.
        starts: Further starts, positions ``(s, N, 2)`` or poses ``(s, N, 3)`` (m), e.g. the
            start of a run; they must be free.

    Returns:
        The finding as a :class:`MultiKCheck`.
    """
    world = nav.world
    rho = world.free_radius
    c0 = np.asarray(world.workspace.center, dtype=float)
    n = nav.n_robots
    goal = nav.goals[:, :2]
    rng = np.random.default_rng(seed)
    x = world.sample_free(rng, samples, margin=5e-3 * rho)
    if starts is not None:
        extra = np.asarray(starts, dtype=float)
        x = np.concatenate([x, extra.reshape(-1, n, extra.shape[-1])[..., :2]])
    total = len(x)

    def full(p: np.ndarray) -> np.ndarray:
        return np.concatenate([p, np.broadcast_to(nav.goals[:, 2:], p.shape[:-1] + (1,))], -1)

    def f_and_g(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        log_phi, grad = nav._evaluate(full(p), want_grad=True)
        phi = np.maximum(np.exp(log_phi), 1e-300)
        return log_phi, grad[..., :2] / phi[:, None, None]  # d log phi = grad phi / phi

    fx, gx = f_and_g(x)
    step = np.full(total, 0.05 * rho)
    active = np.ones(total, dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        gn = np.linalg.norm(gx[idx].reshape(idx.size, -1), axis=1)
        gn = np.where(gn > 0, gn, 1.0)
        trial = x[idx] - step[idx, None, None] * gx[idx] / gn[:, None, None]
        ft, gt = f_and_g(trial)
        better = ft < fx[idx]
        acc = idx[better]
        x[acc], fx[acc], gx[acc] = trial[better], ft[better], gt[better]
        step[idx] = np.where(better, np.minimum(step[idx] * 1.2, 0.05 * rho), step[idx] * 0.5)
        dist = np.linalg.norm((x[idx] - goal).reshape(idx.size, -1), axis=1)
        active[idx[(dist <= 1e-3 * rho) | (step[idx] < 1e-12 * rho)]] = False
    dist = np.linalg.norm((x - goal).reshape(total, -1), axis=1)
    converged = dist <= 1e-3 * rho
    spurious: list[np.ndarray] = []
    saddles: list[np.ndarray] = []
    verdicts: list[tuple[np.ndarray, bool]] = []  # (stalled end, reached the goal after polish)

    def f_norm(z: np.ndarray) -> tuple[float, np.ndarray]:
        lp, gp = f_and_g((c0 + rho * z.reshape(n, 2))[None])
        return float(lp[0]), gp[0].ravel() * rho

    for i in np.flatnonzero(~converged):
        seen = [v for end, v in verdicts if np.linalg.norm(x[i] - end) <= 1e-2 * rho]
        if seen:
            converged[i] = seen[0]
            continue
        res = optimize.minimize(f_norm, ((x[i] - c0) / rho).ravel(), jac=True, method="L-BFGS-B")
        p = c0 + rho * res.x.reshape(n, 2)
        verdicts.append((x[i].copy(), bool(np.linalg.norm(p - goal) <= 1e-2 * rho)))
        if verdicts[-1][1]:
            converged[i] = True
            continue
        if not np.all(world.clearance(p) > 0) or not np.all(world.pairwise_clearance(p) > 0):
            continue
        h = 1e-6
        cols = [(f_norm(res.x + h * e)[1] - f_norm(res.x - h * e)[1]) / (2 * h)
                for e in np.eye(2 * n)]
        hess = np.array(cols)
        lowest = float(np.linalg.eigvalsh((hess + hess.T) / 2)[0])
        found = spurious if lowest > 0 else saddles
        if all(np.linalg.norm(p - o) > 1e-2 * rho for o in found):
            found.append(p)
    return MultiKCheck(
        k=float(nav.k),
        ok=not spurious,
        n_samples=total,
        n_converged=int(converged.sum()),
        spurious_minima=tuple(_as_config(p) for p in spurious),
        saddles=tuple(_as_config(p) for p in saddles),
        tried=(float(nav.k),),
        starts_converged=tuple(bool(c) for c in converged[samples:]),
    )


def choose_k_multi(
    nav: TeamNavigationFunction,
    *,
    k_max: float = 50.0,
    step: float = 1.0,
    samples: int = 512,
    seed: int = 0,
    starts: np.ndarray | None = None,
) -> tuple[TeamNavigationFunction, MultiKCheck]:
    """Validate ``nav.k`` and raise it by ``step`` until :func:`check_k_multi` passes.

    ``samples``, ``seed`` and ``starts`` are passed on to :func:`check_k_multi`.

    Returns:
        The function with the first passing k, and the check (``tried`` lists every k).

    Raises:
        ScenarioError: No k up to ``k_max`` passes.
    """
    tried: list[float] = []
    k = float(nav.k)
    result = None
    while k <= k_max:
        result = check_k_multi(nav.with_k(k), samples=samples, seed=seed, starts=starts)
        tried.append(k)
        if result.ok:
            return nav.with_k(k), MultiKCheck(**{**result.__dict__, "tried": tuple(tried)})
        k += step
    last = [] if result is None else list(result.spurious_minima)
    raise ScenarioError(
        f"navigation.k: no k in [{nav.k}, {k_max}] removes the spurious local minima of the "
        f"multi-robot function (last found at {last}); give the robots more room"
    )
