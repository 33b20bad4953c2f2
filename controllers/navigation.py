"""The Rimon-Koditschek navigation function of N >= 1 disc robots: one kernel, two views.

One robot's function is the team's of one: :class:`NavigationFunction` (poses ``(n, 3)``) and
:class:`TeamNavigationFunction` (configurations ``(m, N, 3)``) both evaluate the one kernel,
:func:`evaluate` on a :class:`Frame`, in logs (no power of gamma or product of betas over- or
underflows for any k >= 1), with the precision fix of :func:`log_phi_from_parts` in one place.
They differ only in how ``log phi`` is formed (``plateau``): the one robot takes the exact form
only on the plateau far from the goal (:data:`PLATEAU`, which the shipped runs' bits rest on),
the team everywhere; the two forms agree to rounding, not bit for bit.
The k checks are :mod:`controllers.grid_check` (one robot) and :mod:`controllers.team_check`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.errors import ScenarioError
from controllers.team_world import MultiRobotWorld
from controllers.world import SphereWorld

PLATEAU = 1e-10
"""``|log phi|`` below which log phi is formed as ``-log(1 + beta / gamma^k) / k``.

``log gamma - log(gamma^k + beta) / k`` loses ``eps |log gamma| / |log phi|`` of relative
precision (about 1e-6 at this threshold, for ``|log gamma| < 10``); below it the second form
is used, which is exact to rounding but was not the one the shipped scenarios ran with.
"""


def log_phi_from_parts(lg: np.ndarray, lb: np.ndarray, free: np.ndarray, k: float, *,
                       plateau: float = PLATEAU) -> np.ndarray:
    """The log of phi from ``log gamma``, ``log beta`` and the free mask (0 outside the free set).

    ``log gamma - log(gamma^k + beta) / k``; where beta << gamma^k (near the walls, or far from
    the goal at large k) that difference cancels to rounding noise, even to 0 or a positive
    value, and 1 - phi, which the -log(1 - phi) shaping divides by, is lost. There the equal
    form ``-log(1 + beta / gamma^k) / k`` keeps its relative precision (about 10 eps in
    ``1 - phi`` everywhere). It is used where ``|log phi| < plateau``: the one robot's default,
    :data:`PLATEAU`, keeps every value the difference gives to 6 digits, so the shipped
    scenarios' runs stay bit-identical; ``plateau = inf`` (the team's function, which never ran
    with the difference) takes the exact form everywhere.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        big_l = np.logaddexp(k * lg, lb)  # log(gamma^k + beta)
        log_phi = np.where(free, lg - big_l / k, 0.0)
        exact = -np.logaddexp(0.0, lb - k * lg) / k
    return np.where(free & (exact > -plateau), exact, log_phi)


class LogPhiEvaluations:
    """Phi's public evaluations from one ``_evaluate(q, want_grad) -> (log phi, grad phi)``.

    The one place a navigation function's batch handling and its value, gradient and log forms
    live (:class:`NavigationFunction`, ``controllers.transformation.TransformationNavigation``).
    """

    def _evaluate(self, q: np.ndarray, want_grad: bool) -> tuple[np.ndarray, np.ndarray | None]:
        raise NotImplementedError

    @staticmethod
    def _batch(q: np.ndarray) -> tuple[np.ndarray, bool]:
        arr = np.asarray(q, dtype=float)
        single = arr.ndim == 1
        arr = np.atleast_2d(arr)
        if arr.shape[-1] != 3 or arr.ndim != 2:
            raise ValueError(f"q must have shape (3,) or (n, 3), got {np.shape(q)}")
        return arr, single

    def log_value(self, q: np.ndarray) -> np.ndarray:
        """Log of phi (keeps the order of values where phi rounds to 1); ``()`` or ``(n,)``."""
        arr, single = self._batch(q)
        out, _ = self._evaluate(arr, want_grad=False)
        return out[0] if single else out

    def value(self, q: np.ndarray) -> np.ndarray:
        """Phi in [0, 1] at poses ``(3,)`` or ``(n, 3)`` (m, m, rad); 1 outside the free set."""
        return np.exp(self.log_value(q))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """World-frame gradient ``[dphi/dx, dphi/dy, dphi/dtheta]`` (1/m, 1/m, 1/rad)."""
        arr, single = self._batch(q)
        _, grad = self._evaluate(arr, want_grad=True)
        return grad[0] if single else grad

    def log_value_and_gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Log of phi (precise where phi rounds to 0 or 1) and the gradient of phi, one pass."""
        arr, single = self._batch(q)
        log_phi, grad = self._evaluate(arr, want_grad=True)
        return (log_phi[0], grad[0]) if single else (log_phi, grad)

    def value_and_gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both phi and its gradient in one pass (see :meth:`value` and :meth:`gradient`)."""
        arr, single = self._batch(q)
        log_phi, grad = self._evaluate(arr, want_grad=True)
        phi = np.exp(log_phi)
        return (phi[0], grad[0]) if single else (phi, grad)


@dataclass(frozen=True)
class Frame:
    """The constants of phi for N robots in one world, every length divided by ``rho``.

    ``rho = R_0 - min_i r_i`` (for one robot its free radius), ``p~ = (p - c_0) / rho``.

    Attributes:
        c0: Workspace centre ``(2,)`` (m).
        rho: The normalising length (m).
        goals: Normalised goal positions ``(N, 2)``.
        goal_theta: Goal headings ``(N,)`` (rad).
        lengths: Heading lengths ``L_i`` ``(N,)`` (m).
        h2: ``(L_i / rho)^2`` ``(N,)``, the heading terms' weights.
        ratio: ``rho_i / rho = (R_0 - r_i) / rho`` ``(N,)`` (1 for the smallest robot).
        centers: Normalised obstacle centres ``(M, 2)``.
        radii: Normalised obstacle radii inflated by each robot ``(N, M)``.
        pairs: Robot pairs ``(P, 2)``, ``i < j``.
        contact: Normalised ``r_i + r_j`` per pair ``(P,)``.
    """

    c0: np.ndarray
    rho: float
    goals: np.ndarray
    goal_theta: np.ndarray
    lengths: np.ndarray
    h2: np.ndarray
    ratio: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    pairs: np.ndarray
    contact: np.ndarray

    @staticmethod
    def of(world: MultiRobotWorld | SphereWorld, goals: np.ndarray,
           heading_lengths: np.ndarray) -> Frame:
        """The frame of a team's world (or one robot's), goals ``(N, 3)``, lengths ``(N,)``."""
        if isinstance(world, SphereWorld):
            rho, robot_r = world.free_radius, np.array([world.robot_radius])
            pairs, contact = np.empty((0, 2), dtype=int), np.empty(0)
        else:
            rho, robot_r = world.free_radius, world.radius_array
            pairs, contact = world.pairs, world.contact_distances / rho
        c0 = np.asarray(world.workspace.center, dtype=float)
        ob_r = np.asarray([ob.radius for ob in world.obstacles], dtype=float)
        centers = np.asarray([ob.center for ob in world.obstacles], dtype=float).reshape(-1, 2)
        return Frame(
            c0=c0, rho=rho, goals=(goals[:, :2] - c0) / rho, goal_theta=goals[:, 2],
            lengths=heading_lengths, h2=(heading_lengths / rho) ** 2,
            ratio=(world.workspace.radius - robot_r) / rho,
            centers=(centers - c0) / rho, radii=(ob_r[None, :] + robot_r[:, None]) / rho,
            pairs=pairs, contact=contact)


def terms(f: Frame, q: np.ndarray) -> dict[str, np.ndarray]:
    """gamma, its gradient and every factor of beta (with theirs) at configurations ``(m, N, 3)``.

    * ``gamma = sum_i |p~_i - g~_i|^2 + (L_i / rho)^2 4 sin^2((theta_i - theta_gi) / 2)``
      (``2 (1 - cos d)`` written as ``4 sin^2(d/2)``: smooth, 2pi-periodic, no cancellation);
    * ``beta_i0 = (rho_i / rho)^2 - |p~_i|^2``, ``beta_io = |p~_i - c~_o|^2 - ((r_o + r_i)/rho)^2``;
    * ``beta_ij = |p~_i - p~_j|^2 - ((r_i + r_j) / rho)^2`` for ``i < j``.

    Returns:
        ``gamma (m,)``, ``dgamma (m, N, 3)`` (wrt ``p~_i, theta_i``), ``own (m, N, 1 + M)``
        (robot i's boundary, then obstacle factors), ``down (m, N, 1 + M, 2)`` (their gradients
        wrt ``p~_i``), ``pair (m, P)`` and ``dpair (m, P, 2)`` (wrt ``p~_i``; ``p~_j``: minus).
    """
    p = (q[..., :2] - f.c0) / f.rho  # (m, N, 2)
    dth = q[..., 2] - f.goal_theta  # (m, N)
    dp = p - f.goals
    gamma_i = np.sum(dp**2, axis=2) + 4 * f.h2 * np.sin(dth / 2) ** 2  # (m, N)
    dgamma = np.concatenate([2 * dp, (2 * f.h2 * np.sin(dth))[..., None]], axis=2)
    diff = p[:, :, None, :] - f.centers[None, None, :, :]  # (m, N, M, 2)
    own = np.concatenate(
        [(f.ratio**2 - np.sum(p**2, axis=2))[..., None], np.sum(diff**2, axis=3) - f.radii**2],
        axis=2,
    )
    down = np.concatenate([-2 * p[:, :, None, :], 2 * diff], axis=2)
    pr = f.pairs
    dpair = p[:, pr[:, 0], :] - p[:, pr[:, 1], :]
    pair = np.sum(dpair**2, axis=2) - f.contact**2
    return {"gamma": gamma_i.sum(axis=1), "dgamma": dgamma, "own": own, "down": down,
            "pair": pair, "dpair": 2 * dpair}


def log_parts(f: Frame, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """``log gamma``, ``log beta``, the free mask and the terms at ``(m, N, 3)`` (any k)."""
    t = terms(f, q)
    m = len(q)
    betas = np.concatenate([t["own"].reshape(m, -1), t["pair"]], axis=1)  # (m, F)
    free = np.all(betas > 0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.log(t["gamma"])  # -inf at the goal
        lbi = np.log(np.where(betas > 0, betas, 1.0))  # (m, F)
    t["lbi"] = lbi
    return lg, lbi.sum(axis=1), free, t


def evaluate(f: Frame, q: np.ndarray, k: float, want_grad: bool, *, plateau: float
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """``log phi (m,)`` and, with ``want_grad``, ``grad phi (m, N, 3)`` at ``(m, N, 3)``.

    ``grad phi = (1 - s) phi / gamma grad gamma - (phi / k) sum_f w_f grad beta_f`` with
    ``1 - s = beta / (gamma^k + beta)`` and ``w_f = (beta / beta_f) / (gamma^k + beta)``, all
    formed from logs. Outside the free set phi is 1 and its gradient 0. ``plateau`` is passed
    to :func:`log_phi_from_parts`.
    """
    lg, lb, free, t = log_parts(f, q)
    log_phi = log_phi_from_parts(lg, lb, free, k, plateau=plateau)
    if not want_grad:
        return log_phi, None
    m, n = q.shape[:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        big_l = np.logaddexp(k * lg, lb)  # log(gamma^k + beta)
    phi = np.exp(log_phi)
    phi_over_gamma = np.exp(-big_l / k)
    one_minus_s = np.exp(lb - big_l)
    wf = np.exp(lb[:, None] - t["lbi"] - big_l[:, None])  # (m, F)
    n_own = t["own"].shape[2]
    w_own = wf[:, : n * n_own].reshape(m, n, n_own)
    dbeta = np.einsum("mnf,mnfd->mnd", w_own, t["down"])  # (m, N, 2)
    pr = f.pairs
    if len(pr):
        contrib = wf[:, n * n_own :, None] * t["dpair"]  # (m, P, 2)
        np.add.at(dbeta, (slice(None), pr[:, 0]), contrib)
        np.add.at(dbeta, (slice(None), pr[:, 1]), -contrib)
    grad = (one_minus_s * phi_over_gamma)[:, None, None] * t["dgamma"]
    grad[..., :2] -= (phi / k)[:, None, None] * dbeta
    grad[..., :2] /= f.rho  # d/dp = d/dp~ / rho
    grad[~free] = 0.0
    return log_phi, grad


def goal_hessian(f: Frame, k: float, goals: np.ndarray) -> np.ndarray:
    """Diagonal of the Hessian of phi at the goal, one row per robot ``(N, 3)``.

    Near the goal ``phi = gamma beta_g^(-1/k) + O(|dQ|^4)`` and gamma has no gradient there, so
    the Hessian is ``beta_g^(-1/k) diag(2/rho^2, 2/rho^2, 2 (L_i/rho)^2)`` per robot, exactly.
    """
    t = terms(f, goals[None])
    beta_g = float(np.prod(t["own"][0]) * np.prod(t["pair"][0]))
    n = len(goals)
    rows = np.stack([np.ones(n), np.ones(n), f.lengths**2])
    return 2 * beta_g ** (-1 / k) * rows.T / f.rho**2


def _check_k(k: float) -> None:
    if not (math.isfinite(k) and k >= 1):
        raise ScenarioError(f"navigation.k must be a finite number >= 1, got {k}")


@dataclass(frozen=True)
class NavigationFunction(LogPhiEvaluations):
    """phi(q) = gamma / (gamma^k + beta)^(1/k) of one robot: the kernel's team of one.

    Lengths are normalised by the free workspace radius ``rho = R0 - r_robot`` (so beta_0 is in
    [0, 1] and k does not depend on the unit of length); the terms are :func:`terms`' with
    N = 1: ``beta_0 = 1 - |p~|^2``, ``beta_i = |p~ - c~_i|^2 - r~_i^2`` (radii inflated by the
    robot), ``gamma = |p~ - g~|^2 + (L_theta / rho)^2 * 4 sin^2((theta - theta_goal) / 2)``.
    ``L_theta`` (m) turns a heading error into a length: by default the robot radius, i.e. the
    arc its rim sweeps. ``log phi`` is formed with :data:`PLATEAU` (the shipped runs' bits).

    Attributes:
        world: The sphere world.
        goal: Goal pose ``[x, y, theta]`` (m, m, rad), shape ``(3,)``.
        k: Exponent, >= 1 (larger gives fewer spurious minima but a flatter function).
        heading_length: ``L_theta`` in m; ``None`` means the robot radius (or rho/4 if that is 0).
    """

    world: SphereWorld
    goal: np.ndarray
    k: float
    heading_length: float | None = None

    def __post_init__(self) -> None:
        goal = self.world.check_pose(self.goal, "robot.goal")
        object.__setattr__(self, "goal", goal)
        _check_k(self.k)
        if self.heading_length is None:
            r = self.world.robot_radius
            object.__setattr__(self, "heading_length", r if r > 0 else self.world.free_radius / 4)
        if not (math.isfinite(self.heading_length) and self.heading_length > 0):
            raise ScenarioError(
                f"navigation.heading_length must be > 0 m, got {self.heading_length}"
            )
        object.__setattr__(self, "_frame", Frame.of(
            self.world, goal[None], np.array([float(self.heading_length)])))

    def log_parts(self, q: np.ndarray, chunk: int = 8192
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``log gamma``, ``log beta`` and the free mask at poses ``(n, 3)``, in chunks.

        These do not depend on k: :func:`log_phi_from_parts` turns them into log phi for any k
        (what :func:`controllers.grid_check.choose_k` uses to try many k on one grid). Chunks
        of ``chunk`` poses keep the ``(n, m)`` obstacle terms within ``chunk * m * 48`` bytes.
        """
        parts = [log_parts(self._frame, q[i : i + chunk, None])[:3]
                 for i in range(0, len(q), chunk)]
        if not parts:
            return np.empty(0), np.empty(0), np.empty(0, dtype=bool)
        lg, lb, free = (np.concatenate(x) for x in zip(*parts, strict=True))
        return lg, lb, free

    def _evaluate(self, q: np.ndarray, want_grad: bool) -> tuple[np.ndarray, np.ndarray | None]:
        log_phi, grad = evaluate(self._frame, q[:, None], self.k, want_grad, plateau=PLATEAU)
        return log_phi, None if grad is None else grad[:, 0]

    def goal_hessian(self) -> np.ndarray:
        """Diagonal of the Hessian of phi at the goal ``(3,)`` (1/m^2, 1/m^2, 1/rad^2)."""
        return goal_hessian(self._frame, self.k, self.goal[None])[0]

    def with_k(self, k: float) -> NavigationFunction:
        """The same function with another exponent."""
        return NavigationFunction(self.world, self.goal, k, self.heading_length)


@dataclass(frozen=True)
class TeamNavigationFunction(LogPhiEvaluations):
    """phi(Q) = gamma / (gamma^k + beta)^(1/k) on the stacked configuration of N robots.

    One central function serves all robots (as MiCRoN's central controller): ``Q = (q_1, ...,
    q_N)``, ``gamma = sum_i gamma_i``, ``beta = prod_i [beta_i0 prod_o beta_io] prod_{i<j}
    beta_ij`` (:func:`terms`), every length divided by ``rho = R_0 - min_i r_i``.
    docs/navigation.md ("Several robots") says why this form and not relation verification.
    ``log phi`` is in its exact form everywhere (``plateau = inf``: ``-log1p(beta / gamma^k) /
    k`` resolves ``1 - phi`` down to 1e-300 on the plateau far from the goal, which the
    ``-log(1 - phi)`` shaping and :func:`controllers.team_check.check_k_multi` need). For N = 1
    the terms and their order are :class:`NavigationFunction`'s; only the plateau differs.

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
        _check_k(self.k)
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
        object.__setattr__(self, "_frame", Frame.of(self.world, self.goals, arr))

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return self.world.n_robots

    def _evaluate(self, q: np.ndarray, want_grad: bool) -> tuple[np.ndarray, np.ndarray | None]:
        return evaluate(self._frame, q, self.k, want_grad, plateau=math.inf)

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
        """Diagonal of the Hessian of phi at the goal, one row per robot ``(N, 3)``."""
        return goal_hessian(self._frame, self.k, self.goals)

    def with_k(self, k: float) -> TeamNavigationFunction:
        """The same function with another exponent."""
        return TeamNavigationFunction(self.world, self.goals, k, self.heading_lengths)
