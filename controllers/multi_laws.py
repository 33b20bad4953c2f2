"""One central controller for N robots: eq. (5) per robot on its block of the stacked gradient."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers.errors import ScenarioError
from controllers.laws import Argmax, check_hysteresis, favoured_law, whole_space_law
from controllers.line_search import LineSearch
from controllers.navigation import TeamNavigationFunction
from controllers.shaping import Shaping, log_shaped, to_body_frame


class MultiController(Protocol):
    """The interface of a central law for N robots, for every multi-robot simulator.

    ``commands(Q, previous)`` maps configurations ``(m, N, 3)`` (m, m, rad) to body velocities
    ``(m, N, 3)`` (m/s, m/s, rad/s), each robot in its own body frame, and the favoured axis of
    each robot ``(m, N)`` (0 x, 1 y, 2 theta, -1 whole space). ``previous`` are the axes of the
    previous control instant (None or -1 at the first).
    """

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Body velocities ``(m, N, 3)`` and favoured axes ``(m, N)`` for ``(m, N, 3)``."""
        ...


def _per_robot_limits(u_max: object, n: int) -> np.ndarray:
    arr = np.asarray(u_max, dtype=float)
    if arr.shape not in ((3,), (n, 3)):
        raise ScenarioError(
            f"controller.u_max must be 3 positive numbers or one such triple per robot ({n}), "
            f"got shape {list(arr.shape)}"
        )
    arr = np.array(np.broadcast_to(arr, (n, 3)))
    for i, row in enumerate(arr):
        if not np.all(np.isfinite(row)) or np.any(row <= 0):
            raise ScenarioError(f"robots[{i}].u_max must be 3 positive numbers, got {row.tolist()}")
    return arr


def _per_robot_scalar(value: object, n: int, what: str, unit: str, *, low: float) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape == (1,):
        arr = np.repeat(arr, n)
    if arr.shape != (n,):
        raise ScenarioError(f"controller.{what} must be one number or {n}, got {arr.tolist()}")
    for i, v in enumerate(arr):
        if not (math.isfinite(v) and v > low):
            raise ScenarioError(f"robots[{i}].{what} must be > {low:g}{unit}, got {v}")
    return arr


def _axis_scales(nav: TeamNavigationFunction, argmax: Argmax) -> np.ndarray:
    """``(N, 3)``: ``[1, 1, L_i]`` for the rate rule (a in 1/m on every axis), ones for paper."""
    ones = np.ones(nav.n_robots)
    if argmax is Argmax.PAPER:
        return np.stack([ones, ones, ones], axis=1)
    return np.stack([ones, ones, nav.heading_lengths], axis=1)


def _body_gradients(nav: TeamNavigationFunction, q: np.ndarray, shaping: Shaping) -> np.ndarray:
    log_phi, grad = nav.log_value_and_gradient(q)
    if shaping is Shaping.LOG:
        grad = log_shaped(grad, log_phi)
    return to_body_frame(grad, q[..., 2])


def _configurations(q: np.ndarray, n: int) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape == (n, 3):
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (n, 3):
        raise ValueError(f"Q must have shape ({n}, 3) or (m, {n}, 3), got {np.shape(q)}")
    return arr


@dataclass(frozen=True)
class MultiFavouredController:
    """Proposition 1 for each robot: robot i moves along one of its body axes at a time.

    Robot i takes its block ``g_i = R(theta_i)^T grad_i V`` of the stacked gradient and applies
    eq. (5) with its own limits, ``a`` and hysteresis (:func:`~controllers.laws.favoured_law`,
    the same code as :class:`~controllers.laws.FavouredController`). One object commands all
    robots, as MiCRoN's central controller did.

    Attributes:
        nav: The multi-robot navigation function.
        u_max: Drive limits ``(3,)`` for all or ``(N, 3)`` per robot (m/s, m/s, rad/s).
        a: Saturation constant (1/m), one or ``(N,)``.
        argmax: Axis selection rule (one for the team).
        shaping: Potential descended (phi, or -log(1 - phi)).
        hysteresis: h >= 1, one or ``(N,)`` (see :class:`~controllers.laws.FavouredController`).
        line_search: None (the paper's law), or a :class:`~controllers.line_search.LineSearch`
            that shortens the team's held step where it would not lower V (one factor for all
            robots, so each keeps its axis and sign).
    """

    nav: TeamNavigationFunction
    u_max: np.ndarray
    a: float | np.ndarray = 1.0
    argmax: Argmax = Argmax.RATE
    shaping: Shaping = Shaping.NONE
    hysteresis: float | np.ndarray = 1.0
    line_search: LineSearch | None = None

    def __post_init__(self) -> None:
        n = self.nav.n_robots
        object.__setattr__(self, "u_max", _per_robot_limits(self.u_max, n))
        object.__setattr__(self, "a", _per_robot_scalar(self.a, n, "a", " (1/m)", low=0.0))
        object.__setattr__(self, "argmax", Argmax(self.argmax))
        object.__setattr__(self, "shaping", Shaping(self.shaping))
        h = np.asarray(self.hysteresis, dtype=float).reshape(-1)
        h = np.repeat(h, n) if h.shape == (1,) else h
        if h.shape != (n,):
            raise ScenarioError(f"hysteresis must be one number or {n}, got {h.tolist()}")
        for i, v in enumerate(h):
            try:
                check_hysteresis(v)
            except ScenarioError as err:
                raise ScenarioError(f"robots[{i}].{err}") from None
        object.__setattr__(self, "hysteresis", h)

    @property
    def a_vec(self) -> np.ndarray:
        """Per-robot, per-axis saturation constants ``(N, 3)`` (1/m, 1/m, 1/rad)."""
        return self.a[:, None] * _axis_scales(self.nav, self.argmax)

    def goal_rates(self) -> np.ndarray:
        """Linear decay rates ``lambda_i`` (1/s) of each robot's axes near the goal ``(N, 3)``."""
        return self.u_max * self.nav.goal_hessian() / self.a_vec

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law: body velocities ``(m, N, 3)`` and axes ``(m, N)`` for ``(m, N, 3)``.

        ``previous`` ``(m, N)`` are the axes chosen last time (-1 or None: no preference).
        """
        n = self.nav.n_robots
        q = _configurations(q, n)
        m = len(q)
        g = _body_gradients(self.nav, q, self.shaping).reshape(m * n, 3)
        prev = None if previous is None else np.broadcast_to(previous, (m, n)).reshape(-1)
        u, j = favoured_law(
            g,
            np.broadcast_to(self.u_max, (m, n, 3)).reshape(-1, 3),
            np.broadcast_to(self.a_vec, (m, n, 3)).reshape(-1, 3),
            rate=self.argmax is Argmax.RATE,
            hysteresis=np.broadcast_to(self.hysteresis, (m, n)).reshape(-1),
            previous=prev,
        )
        u = u.reshape(m, n, 3)
        if self.line_search is not None:  # on the joint step: V is the team's
            u = self.line_search.apply(self.nav, self.shaping, q, u, g.reshape(m, n, 3))
        return u, j.reshape(m, n)


@dataclass(frozen=True)
class MultiWholeSpaceController:
    """Baseline for each robot: ``u_i = -G_i g_i``, scaled down to robot i's own limits.

    ``G_i = u_i^max / (a_i [1, 1, L_i])`` as in :class:`~controllers.laws.WholeSpaceController`.
    Each robot is scaled on its own (a positive factor per robot), so every robot's term of
    ``dV/dt`` stays non-positive.

    Attributes:
        nav: The multi-robot navigation function.
        u_max: Drive limits ``(3,)`` or ``(N, 3)`` (m/s, m/s, rad/s).
        a: Gain constant (1/m), one or ``(N,)``.
        shaping: Potential descended.
        line_search: As :attr:`MultiFavouredController.line_search`.
    """

    nav: TeamNavigationFunction
    u_max: np.ndarray
    a: float | np.ndarray = 1.0
    shaping: Shaping = Shaping.NONE
    line_search: LineSearch | None = None

    def __post_init__(self) -> None:
        n = self.nav.n_robots
        object.__setattr__(self, "u_max", _per_robot_limits(self.u_max, n))
        object.__setattr__(self, "a", _per_robot_scalar(self.a, n, "a", " (1/m)", low=0.0))
        object.__setattr__(self, "shaping", Shaping(self.shaping))

    @property
    def gain(self) -> np.ndarray:
        """``G`` per robot ``(N, 3)`` (m^2/s, m^2/s, rad^2/s)."""
        return self.u_max / (self.a[:, None] * _axis_scales(self.nav, Argmax.RATE))

    def goal_rates(self) -> np.ndarray:
        """Linear decay rates ``lambda_i`` (1/s) of each robot's axes near the goal ``(N, 3)``."""
        return self.gain * self.nav.goal_hessian()

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law: velocities ``(m, N, 3)`` and ``-1`` axes ``(m, N)``.

        ``previous`` is accepted for the :class:`MultiController` interface and not used.
        """
        n = self.nav.n_robots
        q = _configurations(q, n)
        m = len(q)
        g = _body_gradients(self.nav, q, self.shaping).reshape(m * n, 3)
        u = whole_space_law(
            g,
            np.broadcast_to(self.gain, (m, n, 3)).reshape(-1, 3),
            np.broadcast_to(self.u_max, (m, n, 3)).reshape(-1, 3),
        ).reshape(m, n, 3)
        if self.line_search is not None:
            u = self.line_search.apply(self.nav, self.shaping, q, u, g.reshape(m, n, 3))
        return u, np.full((m, n), -1)


def multi_a_for_period(
    nav: TeamNavigationFunction,
    u_max: np.ndarray,
    dt: float,
    *,
    target: float = 1.0,
    argmax: Argmax | str = Argmax.RATE,
) -> np.ndarray:
    """Per-robot ``a`` (1/m) for which the sampled law does not overshoot at the goal, ``(N,)``.

    The goal Hessian is diagonal per robot (:meth:`TeamNavigationFunction.goal_hessian`), so
    each robot's axes decay as in :func:`~controllers.laws.a_for_period`; this returns the ``a_i``
    giving ``max_axes lambda dt = target`` for each robot.
    """
    limits = _per_robot_limits(u_max, nav.n_robots)
    rates = limits * nav.goal_hessian() / _axis_scales(nav, Argmax(argmax))  # lambda * a
    return rates.max(axis=1) * dt / target
