"""Several disc robots in one sphere world: the centralised multi-robot navigation function.

The configuration is stacked, ``Q = (q_1, ..., q_N)`` with ``q_i = [x_i, y_i, theta_i]``, and one
function of it serves all robots (one central controller, as in MiCRoN):

    phi(Q) = gamma / (gamma^k + beta)^(1/k),   gamma = sum_i gamma_i,
    beta = prod_i [beta_i0 prod_o beta_io] * prod_{i<j} beta_ij,

with every length divided by ``rho = R_0 - min_i r_i``. ``gamma_i`` is the single-robot goal term
(position and heading), ``beta_i0``/``beta_io`` are robot i's boundary and obstacle factors in its
own configuration-space world (radii inflated by r_i), and ``beta_ij = |p_i - p_j|^2 - (r_i +
r_j)^2`` keeps robots i and j apart. For one robot this is :class:`NavigationFunction` (to
rounding). docs/navigation.md ("Several robots") says why this form and not relation
verification. The world is :class:`~controllers.multi_world.MultiRobotWorld`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from controllers.errors import ScenarioError
from controllers.multi_world import MultiRobotWorld
from controllers.navigation import LogPhiEvaluations, log_phi_from_parts


@dataclass(frozen=True)
class MultiNavigationFunction(LogPhiEvaluations):
    """phi(Q) = gamma / (gamma^k + beta)^(1/k) on the stacked configuration of N robots.

    With ``rho = R_0 - min_i r_i``, ``p~ = (p - c_0) / rho`` and ``rho_i = R_0 - r_i``:

    * ``gamma = sum_i |p~_i - g~_i|^2 + (L_i / rho)^2 * 4 sin^2((theta_i - theta_gi) / 2)``;
    * ``beta_i0 = (rho_i / rho)^2 - |p~_i|^2``, ``beta_io = |p~_i - c~_o|^2 - ((r_o + r_i)/rho)^2``;
    * ``beta_ij = |p~_i - p~_j|^2 - ((r_i + r_j) / rho)^2`` for ``i < j``;
    * ``beta`` = the product of all of them.

    Evaluation is in logs as in :class:`NavigationFunction` (no overflow for any k >= 1); outside
    the free set phi is clipped to 1 and its gradient to 0. ``log phi`` is formed by the one
    robot's :func:`~controllers.navigation.log_phi_from_parts`, in its exact form everywhere
    (``-log1p(beta / gamma^k) / k``, which resolves ``1 - phi`` down to 1e-300 on the flat
    plateau far from the goal: ``-log(1 - phi)`` shaping and :func:`check_k_multi` need it). For
    N = 1 the terms and their order are those of :class:`NavigationFunction`; the values agree
    to rounding.

    Attributes:
        world: The shared world.
        goals: Goal poses ``(N, 3)`` (m, m, rad), a free configuration.
        k: Exponent, >= 1.
        heading_lengths: ``L_i`` ``(N,)`` (m); ``None``: each robot's radius.
    """

    world: MultiRobotWorld
    goals: np.ndarray
    k: float
    heading_lengths: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "goals", self.world.check_configuration(self.goals, "goal"))
        if not (math.isfinite(self.k) and self.k >= 1):
            raise ScenarioError(f"navigation.k must be a finite number >= 1, got {self.k}")
        n = self.world.n_robots
        lengths = self.world.radius_array if self.heading_lengths is None else self.heading_lengths
        arr = np.asarray(lengths, dtype=float).reshape(-1)
        if arr.shape == (1,):
            arr = np.repeat(arr, n)
        if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ScenarioError(
                f"navigation.heading_length must be one length > 0 m or {n}, got {arr.tolist()}"
            )
        object.__setattr__(self, "heading_lengths", arr)

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return self.world.n_robots

    # -- internals ---------------------------------------------------------------------------

    def _terms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        w = self.world
        rho = w.free_radius
        c0 = np.asarray(w.workspace.center, dtype=float)
        p = (q[..., :2] - c0) / rho  # (m, N, 2)
        g = (self.goals[:, :2] - c0) / rho  # (N, 2)
        h2 = (self.heading_lengths / rho) ** 2  # (N,)
        dth = q[..., 2] - self.goals[:, 2]  # (m, N)
        dp = p - g
        gamma_i = np.sum(dp**2, axis=2) + 4 * h2 * np.sin(dth / 2) ** 2  # (m, N)
        gamma = gamma_i.sum(axis=1)
        dgamma = np.concatenate([2 * dp, (2 * h2 * np.sin(dth))[..., None]], axis=2)  # (m, N, 3)
        # Each robot's own factors: boundary, then obstacles (m, N, 1 + M), gradients wrt p~_i.
        ratio = (w.workspace.radius - w.radius_array) / rho  # rho_i / rho, 1 for the smallest
        cs = (w.worlds[0].centers - c0) / rho  # (M, 2)
        ob_r = np.asarray([ob.radius for ob in w.obstacles], dtype=float)
        rs = (ob_r[None, :] + w.radius_array[:, None]) / rho  # (N, M), inflated per robot
        diff = p[:, :, None, :] - cs[None, None, :, :]  # (m, N, M, 2)
        own = np.concatenate(
            [(ratio**2 - np.sum(p**2, axis=2))[..., None], np.sum(diff**2, axis=3) - rs**2],
            axis=2,
        )
        down = np.concatenate([-2 * p[:, :, None, :], 2 * diff], axis=2)  # (m, N, 1 + M, 2)
        # Pair factors (m, P) and d beta_ij / d p~_i (m, P, 2) (d/d p~_j is its negative).
        pr = w.pairs
        dpair = p[:, pr[:, 0], :] - p[:, pr[:, 1], :]
        pair = np.sum(dpair**2, axis=2) - (w.contact_distances / rho) ** 2
        return {
            "gamma": gamma,
            "dgamma": dgamma,
            "own": own,
            "down": down,
            "pair": pair,
            "dpair": 2 * dpair,
        }

    def _evaluate(self, q: np.ndarray, want_grad: bool) -> tuple[np.ndarray, np.ndarray | None]:
        t = self._terms(q)
        k = self.k
        m, n = q.shape[:2]
        betas = np.concatenate([t["own"].reshape(m, -1), t["pair"]], axis=1)  # (m, F)
        free = np.all(betas > 0, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            lg = np.log(t["gamma"])  # -inf at the goal
            lbi = np.log(np.where(betas > 0, betas, 1.0))  # (m, F)
            lb = lbi.sum(axis=1)
            big_l = np.logaddexp(k * lg, lb)  # log(gamma^k + beta)
        log_phi = log_phi_from_parts(lg, lb, free, k, plateau=math.inf)  # exact everywhere
        if not want_grad:
            return log_phi, None
        phi = np.exp(log_phi)
        phi_over_gamma = np.exp(-big_l / k)
        one_minus_s = np.exp(lb - big_l)  # beta / (gamma^k + beta)
        # As in NavigationFunction: grad phi = (1-s) phi/gamma grad gamma - (phi/k) sum_f w_f
        # grad beta_f with w_f = (beta / beta_f) / (gamma^k + beta), formed from logs.
        wf = np.exp(lb[:, None] - lbi - big_l[:, None])  # (m, F)
        n_own = t["own"].shape[2]
        w_own = wf[:, : n * n_own].reshape(m, n, n_own)
        dbeta = np.einsum("mnf,mnfd->mnd", w_own, t["down"])  # (m, N, 2)
        pr = self.world.pairs
        if len(pr):
            contrib = wf[:, n * n_own :, None] * t["dpair"]  # (m, P, 2)
            np.add.at(dbeta, (slice(None), pr[:, 0]), contrib)
            np.add.at(dbeta, (slice(None), pr[:, 1]), -contrib)
        grad = (one_minus_s * phi_over_gamma)[:, None, None] * t["dgamma"]
        grad[..., :2] -= (phi / k)[:, None, None] * dbeta
        grad[..., :2] /= self.world.free_radius  # d/dp = d/dp~ / rho
        grad[~free] = 0.0
        return log_phi, grad

    def _batch(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        arr = np.asarray(q, dtype=float)
        shape = (self.n_robots, 3)
        if arr.shape == shape:
            return arr[None], True
        if arr.ndim != 3 or arr.shape[1:] != shape:
            raise ValueError(f"Q must have shape {shape} or (m, *{shape}), got {np.shape(q)}")
        return arr, False

    # -- public: log_value, value, gradient, log_value_and_gradient, value_and_gradient ------
    # (LogPhiEvaluations), on configurations (N, 3) or (m, N, 3) (m, m, rad); the gradient has
    # the shape of q: one [d/dx_i, d/dy_i, d/dtheta_i] block per robot (1/m, 1/m, 1/rad).

    def goal_hessian(self) -> np.ndarray:
        """Diagonal of the Hessian of phi at the goal, one row per robot ``(N, 3)``.

        As for one robot, ``phi = gamma beta_g^(-1/k) + O(|dQ|^4)`` near the goal, so the Hessian
        is ``beta_g^(-1/k) diag(2/rho^2, 2/rho^2, 2 (L_i/rho)^2)`` per robot, exactly.
        """
        t = self._terms(self.goals[None])
        beta_g = float(np.prod(t["own"][0]) * np.prod(t["pair"][0]))
        rho = self.world.free_radius
        rows = np.stack([np.ones(self.n_robots), np.ones(self.n_robots), self.heading_lengths**2])
        return 2 * beta_g ** (-1 / self.k) * rows.T / rho**2

    def with_k(self, k: float) -> MultiNavigationFunction:
        """The same function with another exponent."""
        return MultiNavigationFunction(self.world, self.goals, k, self.heading_lengths)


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
    nav: MultiNavigationFunction,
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
    nav: MultiNavigationFunction,
    *,
    k_max: float = 50.0,
    step: float = 1.0,
    samples: int = 512,
    seed: int = 0,
    starts: np.ndarray | None = None,
) -> tuple[MultiNavigationFunction, MultiKCheck]:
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
