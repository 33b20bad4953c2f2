"""Feedback laws from a navigation function: favoured directions (eq. 5) and whole-space baseline."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from controllers.navigation import NavigationFunction
from controllers.world import ScenarioError


@dataclass(frozen=True)
class Command:
    """One control decision.

    Attributes:
        u: Requested body-frame velocity ``[u_x, u_y, u_theta]`` (m/s, m/s, rad/s), shape ``(3,)``.
        direction: Index of the favoured direction used (0 x, 1 y, 2 theta), or ``None`` for the
            whole-space controller.
    """

    u: np.ndarray
    direction: int | None


class Argmax(str, Enum):
    """How the favoured law picks its axis j."""

    RATE = "rate"
    """j = argmax |g_i| u_i^max: the axis that can lower phi fastest (units consistent)."""
    PAPER = "paper"
    """j = argmax |g_i|, eq. (5) exactly as written (compares 1/m with 1/rad)."""


def rotation(theta: np.ndarray | float) -> np.ndarray:
    """R(theta) of the paper, shape ``(3, 3)`` or ``(n, 3, 3)``."""
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th), np.sin(th)
    z, o = np.zeros_like(th), np.ones_like(th)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def body_gradient(nav: NavigationFunction, q: np.ndarray) -> np.ndarray:
    """g = R(theta)^T grad phi for poses ``(n, 3)``; shape ``(n, 3)`` (1/m, 1/m, 1/rad)."""
    grad = nav.gradient(q)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    return np.stack(
        [c * grad[:, 0] + s * grad[:, 1], -s * grad[:, 0] + c * grad[:, 1], grad[:, 2]], axis=1
    )


def _check_limits(u_max: object, a: float) -> np.ndarray:
    arr = np.asarray(u_max, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ScenarioError(f"controller.u_max must be 3 positive numbers, got {arr.tolist()}")
    if not (math.isfinite(a) and a > 0):
        raise ScenarioError(f"controller.a must be > 0 (1/m), got {a}")
    return arr


@dataclass(frozen=True)
class FavouredController:
    """Proposition 1: move along one body axis at a time, the one chosen by ``argmax``.

    ``u_j = -u_j^max g_j / (a_j + |g_j|)``, other components zero, so ``|u_j| < u_j^max``
    (Corollary 1). With ``Argmax.PAPER`` every ``a_j = a``; with ``Argmax.RATE`` the rotation
    axis uses ``a_theta = a * L_theta`` so ``a`` is one number in 1/m whatever the axis.

    Attributes:
        nav: The navigation function.
        u_max: Drive limits ``[u_x, u_y, u_theta]`` (m/s, m/s, rad/s), shape ``(3,)``.
        a: Saturation constant of eq. (5) in 1/m (> 0); below ``|g| ~ a`` the law is linear.
        argmax: Axis selection rule.
    """

    nav: NavigationFunction
    u_max: np.ndarray
    a: float = 1.0
    argmax: Argmax = Argmax.RATE

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", _check_limits(self.u_max, self.a))
        object.__setattr__(self, "argmax", Argmax(self.argmax))

    @property
    def a_vec(self) -> np.ndarray:
        """Per-axis saturation constants ``(3,)`` (1/m, 1/m, 1/rad)."""
        if self.argmax is Argmax.PAPER:
            return np.full(3, self.a)
        return np.array([self.a, self.a, self.a * self.nav.heading_length])

    def commands(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law for poses ``(n, 3)``: body velocities ``(n, 3)`` and axes ``(n,)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        g = body_gradient(self.nav, q)
        score = np.abs(g) * (self.u_max if self.argmax is Argmax.RATE else 1.0)
        j = np.argmax(score, axis=1)
        rows = np.arange(len(q))
        gj = g[rows, j]
        u = np.zeros_like(g)
        u[rows, j] = -self.u_max[j] * gj / (self.a_vec[j] + np.abs(gj))
        return u, j

    def __call__(self, q: np.ndarray) -> Command:
        """The command for one pose ``(3,)`` (m, m, rad)."""
        u, j = self.commands(q)
        return Command(u[0], int(j[0]))


@dataclass(frozen=True)
class WholeSpaceController:
    """Baseline: ``u = -G g`` with all axes at once, scaled down uniformly to the drive limits.

    The gain ``G_i = u_i^max / a_i`` (``a_i`` as in :attr:`FavouredController.a_vec` with
    ``Argmax.RATE``) makes the baseline match the favoured law's gain in its linear region, so
    the two differ only by actuating one axis or all. Saturation multiplies the whole vector by
    ``min(1, min_i u_i^max / |u_i|)``, which keeps its direction.

    Attributes:
        nav: The navigation function.
        u_max: Drive limits ``(3,)`` (m/s, m/s, rad/s).
        a: Gain constant in 1/m (> 0).
    """

    nav: NavigationFunction
    u_max: np.ndarray
    a: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", _check_limits(self.u_max, self.a))

    @property
    def gain(self) -> np.ndarray:
        """``G`` of the law, shape ``(3,)`` (m^2/s, m^2/s, rad^2/s)."""
        return self.u_max / np.array([self.a, self.a, self.a * self.nav.heading_length])

    def commands(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised law for poses ``(n, 3)``: velocities ``(n, 3)`` and ``-1`` axes ``(n,)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        u = -self.gain * body_gradient(self.nav, q)
        over = np.max(np.abs(u) / self.u_max, axis=1)  # > 1 where a limit is exceeded
        u /= np.maximum(1.0, over)[:, None]
        return u, np.full(len(q), -1)

    def __call__(self, q: np.ndarray) -> Command:
        """The command for one pose ``(3,)`` (m, m, rad)."""
        u, _ = self.commands(q)
        return Command(u[0], None)
