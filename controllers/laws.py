"""Feedback laws from a navigation function: favoured directions (eq. 5) and a whole-space law."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np

from controllers.directions import HalfDirections, axes
from controllers.errors import ScenarioError
from controllers.navigation import NavigationFunction, TeamNavigationFunction


class Controller(Protocol):
    """The one interface every law offers to every simulator (kinematic or physics).

    ``commands(q, previous)`` maps one robot's poses ``(n, 3)`` (m, m, rad) to requested body
    velocities ``(n, 3)`` (m/s, m/s, rad/s) and the favoured axis of each ``(n,)`` (0 x, 1 y,
    2 theta, -1 whole space); a team's law (controllers.central) maps configurations
    ``(m, N, 3)`` to ``(m, N, 3)`` and ``(m, N)``, each robot in its own body frame.
    ``previous`` is the axis returned at the previous control instant (None or -1 at the
    first); a law without hysteresis ignores it.
    """

    def commands(self, q: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Body velocities ``(n, 3)`` and favoured axes ``(n,)`` for poses ``(n, 3)``."""
        ...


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


class Argmax(StrEnum):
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


class Saturation(StrEnum):
    """How a law saturates at the drive limits (issue 10's fair comparison gives both laws one).

    Both shapes have the same gain in the linear region near the goal (``u = -u_max g / a``).
    """

    OWN = "own"
    """Each law its own: eq. (5)'s ``x / (a + x)`` for the favoured law, the hard clip for the
    whole-space law (the paper's two laws)."""
    RATIONAL = "rational"
    """``x / (a + x)`` for both; the whole-space law scales its vector by ``a / (a + |g~|)``."""
    CLIP = "clip"
    """The hard clip for both; the favoured law's speed is ``u_max min(1, |p_k| / a)``."""


def a_for_period(
    nav: NavigationFunction | TeamNavigationFunction,
    u_max: np.ndarray,
    dt: float,
    *,
    target: float = 1.0,
    argmax: Argmax | str = Argmax.RATE,
) -> float | np.ndarray:
    """The smallest ``a`` (1/m) for which the sampled law does not overshoot at the goal.

    Near the goal both laws are linear, ``u_i = -(u_i^max / a_i) H_ii dq_i`` with ``H`` the
    Hessian of phi there (``nav.goal_hessian()``, diagonal per robot), so each axis decays at
    rate ``lambda_i = u_i^max H_ii / a_i``. Held over a period ``dt`` the error is multiplied by
    ``1 - lambda_i dt`` per step: stable if ``lambda_i dt < 2``, monotone if ``<= 1``. This returns
    the ``a`` giving ``max_i lambda_i dt = target``: a float for one robot, one per robot
    ``(N,)`` for a team (``u_max`` ``(3,)`` or ``(N, 3)``).
    """
    team = isinstance(nav, TeamNavigationFunction)
    limits = per_robot_limits(u_max, nav.n_robots) if team else np.asarray(u_max, dtype=float)
    scale = axis_scales(nav, Argmax(argmax))
    rates = limits * nav.goal_hessian() / (scale if team else scale[0])  # lambda * a
    return rates.max(axis=1) * dt / target if team else float(rates.max() * dt / target)


def axis_scales(nav: NavigationFunction | TeamNavigationFunction, argmax: Argmax) -> np.ndarray:
    """``(N, 3)``: ``[1, 1, L_i]`` for the rate rule (a in 1/m on every axis), ones for paper."""
    lengths = nav.heading_lengths if isinstance(nav, TeamNavigationFunction) else \
        np.array([nav.heading_length])
    ones = np.ones(len(lengths))
    return np.stack([ones, ones, ones if argmax is Argmax.PAPER else lengths], axis=1)


def per_robot_limits(u_max: object, n: int) -> np.ndarray:
    """Drive limits ``(3,)`` for all or ``(n, 3)`` per robot, checked, as ``(n, 3)``.

    Raises:
        ScenarioError: A wrong shape, or a limit that is not a finite number > 0 (one line).
    """
    arr = np.asarray(u_max, dtype=float)
    if n == 1:
        arr = arr.reshape(-1)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ScenarioError(f"controller.u_max must be 3 positive numbers, got {arr.tolist()}")
        return arr[None]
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


def per_robot_scalar(value: object, n: int, what: str, unit: str, *, low: float) -> np.ndarray:
    """One number for all or ``(n,)`` per robot, each finite and > ``low``, as ``(n,)``."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape == (1,):
        arr = np.repeat(arr, n)
    if arr.shape != (n,):
        raise ScenarioError(f"controller.{what} must be one number or {n}, got {arr.tolist()}")
    for i, v in enumerate(arr):
        if not (math.isfinite(v) and v > low):
            where = "controller" if n == 1 else f"robots[{i}]"
            raise ScenarioError(f"{where}.{what} must be > {low:g}{unit}, got {v}")
    return arr


def check_hysteresis(hysteresis: float) -> float:
    """Validate a hysteresis factor h (>= 1) and return it as a float.

    Raises:
        ScenarioError: h is not a finite number >= 1.
    """
    if not (np.isfinite(hysteresis) and hysteresis >= 1.0):
        raise ScenarioError(f"hysteresis must be >= 1, got {hysteresis}")
    return float(hysteresis)


@dataclass(frozen=True)
class DirectionTable:
    """A half-direction set resolved for one law, in the body frame.

    Attributes:
        normals: Body-frame directions ``n_k = S^-1 d_k / max_i |(S^-1 d_k)_i|``, ``(K, 3)``
            (largest component +-1, so an axis is exactly +-e_i); S = diag(1, 1, L_theta) for
            "rate", the identity for "paper".
        u_max: Largest multiple of ``n_k`` the law asks, ``(K,)``: ``V_k / |S n_k|`` (given
            speeds) or ``min_i u_i^max / |n_ki|`` (the box rule).
        a: Saturation constants ``a |S n_k|``, ``(K,)`` (a in 1/m; a L_theta for the rotation).
        weight: Score weights: ``u_max`` for "rate" (score ``|g~.d_k| V_k``), ``1/|n_k|`` for
            "paper" (score ``|g.d_k|``).
    """

    normals: np.ndarray
    u_max: np.ndarray
    a: np.ndarray
    weight: np.ndarray

    def speeds(self, scale: np.ndarray) -> np.ndarray:
        """Speed limits ``V_k`` in the scaled space, ``u_max_k |S n_k|`` for ``scale`` = diag S."""
        return self.u_max * np.linalg.norm(self.normals * scale, axis=1)


def direction_table(directions: HalfDirections, u_max: np.ndarray, a: float, scale: np.ndarray,
                    *, rate: bool) -> DirectionTable:
    """Resolve a half-direction set for limits ``u_max (3,)``, ``a`` (1/m) and axis ``scale (3,)``.

    For the six axes this gives exactly eq. (5)'s numbers: ``n = +-e_i``, ``u_max_k = u_i^max``,
    ``a_k = a scale_i`` (``|S e_i| = sqrt(scale_i^2) = scale_i`` in floating point).
    """
    m = directions.vectors / scale
    n = m / np.max(np.abs(m), axis=1, keepdims=True)
    stretch = np.linalg.norm(n * scale, axis=1)  # |S n_k|
    if directions.speeds is None:
        with np.errstate(divide="ignore"):
            lim = np.min(np.where(n != 0, u_max / np.abs(n), np.inf), axis=1)
    else:
        lim = directions.speeds / stretch
    weight = lim if rate else 1.0 / np.linalg.norm(n, axis=1)
    return DirectionTable(n, lim, a * stretch, weight)


def half_direction_law(
    g: np.ndarray,
    normals: np.ndarray,
    u_max: np.ndarray,
    a_vec: np.ndarray,
    weight: np.ndarray,
    *,
    lines: np.ndarray,
    hysteresis: float | np.ndarray = 1.0,
    previous: np.ndarray | None = None,
    clip: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (5) along a set of half-directions: ``u = -u_k^max p_k / (a_k + |p_k|) n_k``.

    ``p_k = g . n_k``; only descent directions (``p_k < 0``) compete, and the one with the
    largest score ``|p_k| w_k`` wins (with :attr:`Argmax.RATE` scaling, ``w_k = u_k^max`` and the
    score is the rate ``|g~ . d_k| V_k`` at which d_k alone lowers V at full speed). The one
    implementation of the favoured law: :func:`favoured_law` is this with the six axes.

    Args:
        g: Body-frame gradients ``(n, 3)`` (1/m, 1/m, 1/rad).
        normals: Body-frame directions ``(K, 3)`` (any positive scaling; u is along them).
        u_max: Largest multiple of each ``n_k`` the law may ask, ``(K,)`` or ``(n, K)``.
        a_vec: Saturation constant of each direction, ``(K,)`` or ``(n, K)`` (units of p_k).
        weight: Score weights ``w_k``, ``(K,)`` or ``(n, K)``.
        lines: ``(K,)`` line label of each direction; the hysteresis boosts the previous
            direction's whole line (for the axes: both senses of the previous axis).
        hysteresis: h >= 1, a scalar or one per row ``(n,)``: the previous line's scores are
            multiplied by h before the argmax.
        previous: Indices into the set chosen last time ``(n,)`` (-1: no preference), or None.
        clip: saturate with the hard clip, ``u = u_k^max min(1, |p_k| / a_k) n_k``
            (:attr:`Saturation.CLIP`), instead of eq. (5)'s ``x / (a + x)``.

    Returns:
        Body velocities ``(n, 3)`` along one direction per row, and the indices k ``(n,)``. Where
        no direction descends (``g = 0`` for a positively spanning set) u = 0 and k = 0.
    """
    n = len(g)
    # p = g . n_k, summed with -0.0 where n_k has a zero so that an axis direction gives g_i
    # (or -g_i) bit for bit, signed zeros included: eq. (5) exactly for the axis set.
    # (np.sum would start from +0.0, so the three terms are added explicitly.)
    t = np.where(normals == 0, -0.0, g[:, None, :] * normals)
    p = t[..., 0] + t[..., 1] + t[..., 2]  # (n, K)
    score = np.abs(p) * np.broadcast_to(weight, p.shape)
    h = np.broadcast_to(np.asarray(hysteresis, dtype=float), (n,))
    if previous is not None and np.any(h > 1.0):
        prev = np.broadcast_to(np.asarray(previous, dtype=int), (n,))
        ok = prev >= 0
        same = ok[:, None] & (lines[None, :] == lines[np.where(ok, prev, 0)][:, None])
        score = np.where(same, score * h[:, None], score)
    k = np.argmax(np.where(p < 0, score, -np.inf), axis=1)
    rows = np.arange(n)
    pk = p[rows, k]
    ak = np.broadcast_to(a_vec, p.shape)[rows, k]
    if clip:
        s = -np.broadcast_to(u_max, p.shape)[rows, k] * np.maximum(pk / ak, -1.0)
    else:
        s = -np.broadcast_to(u_max, p.shape)[rows, k] * pk / (ak + np.abs(pk))
    nk = normals[k]
    u = np.where(nk == 0, 0.0, s[:, None] * nk)
    return u, k


_AXIS_NORMALS = axes().vectors
_AXIS_LINES = axes().lines


def favoured_law(
    g: np.ndarray,
    u_max: np.ndarray,
    a_vec: np.ndarray,
    *,
    rate: bool = True,
    hysteresis: float | np.ndarray = 1.0,
    previous: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (5) on body-frame gradients: one axis per row, ``u_j = -u_j^max g_j / (a_j + |g_j|)``.

    :func:`half_direction_law` with the six signed axes, shared by :class:`FavouredController`
    (default set) and the multi-robot controller (where each row is one robot in one
    configuration).

    Args:
        g: Body-frame gradients ``(n, 3)`` (1/m, 1/m, 1/rad).
        u_max: Drive limits ``(3,)`` or one row per gradient ``(n, 3)`` (m/s, m/s, rad/s).
        a_vec: Per-axis saturation constants ``(3,)`` or ``(n, 3)`` (1/m, 1/m, 1/rad).
        rate: Score axes by ``|g_i| u_i^max`` (:attr:`Argmax.RATE`) or by ``|g_i|`` (``PAPER``).
        hysteresis: h >= 1, a scalar or one per row ``(n,)``: the previous axis's score is
            multiplied by h before the argmax.
        previous: Axes chosen last time ``(n,)`` (-1: no preference), or None.

    Returns:
        Body velocities ``(n, 3)`` with one non-zero entry per row, and the axes ``(n,)``.
    """
    lim = np.repeat(np.broadcast_to(u_max, g.shape), 2, axis=1)
    u, k = half_direction_law(
        g, _AXIS_NORMALS, lim, np.repeat(np.broadcast_to(a_vec, g.shape), 2, axis=1),
        lim if rate else np.ones(6), lines=_AXIS_LINES, hysteresis=hysteresis,
        previous=None if previous is None else axes().indices(previous))
    return u, _AXIS_LINES[k]


def whole_space_law(g: np.ndarray, gain: np.ndarray, u_max: np.ndarray, *,
                    rational: tuple[float, np.ndarray] | None = None) -> np.ndarray:
    """The baseline ``u = -G g``, each row scaled down uniformly to the limits.

    Args:
        g: Body-frame gradients ``(n, 3)``.
        gain: ``G``, ``(3,)`` or ``(n, 3)`` (m^2/s, m^2/s, rad^2/s).
        u_max: Drive limits ``(3,)`` or ``(n, 3)`` (m/s, m/s, rad/s).
        rational: ``(a, scale)`` for :attr:`Saturation.RATIONAL`: ``u = -G g a / (a + |g~|)``
            with ``g~ = g / scale`` (1/m), eq. (5)'s shape on the whole vector; None: the hard
            clip alone.

    Returns:
        Body velocities ``(n, 3)``, each row multiplied by ``min(1, min_i u_i^max / |u_i|)``.
    """
    u = -gain * g
    if rational is not None:
        a, scale = rational
        norm = np.linalg.norm(g / scale, axis=1)
        u = u * (a / (a + norm))[:, None]
    over = np.max(np.abs(u) / u_max, axis=1)  # > 1 where a limit is exceeded
    u /= np.maximum(1.0, over)[:, None]
    return u
