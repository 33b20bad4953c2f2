"""The potential the laws descend: phi or -log(1 - phi), its value and its body-frame gradient."""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from controllers.navigation import NavigationFunction


class Shaping(StrEnum):
    """Which potential the laws descend (both have the same critical points and goal Hessian)."""

    NONE = "none"
    """phi itself, as in the paper."""
    LOG = "log"
    """psi = -log(1 - phi): grad phi / (1 - phi), which undoes phi's flatness far from the goal."""


def body_gradient(
    nav: NavigationFunction, q: np.ndarray, shaping: Shaping | str = Shaping.NONE
) -> np.ndarray:
    """Body-frame gradient g = R(theta)^T grad V, shape ``(n, 3)`` (1/m, 1/m, 1/rad).

    ``V`` is phi, or ``-log(1 - phi)`` with ``Shaping.LOG`` (0 outside the free set).
    """
    grad = nav.gradient(q)
    if Shaping(shaping) is Shaping.LOG:
        grad = log_shaped(grad, nav.log_value(q))
    return to_body_frame(grad, q[..., 2])


def body_gradient_and_log_phi(
    nav: NavigationFunction, q: np.ndarray, shaping: Shaping | str = Shaping.NONE
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`body_gradient` ``(n, 3)`` and ``log phi`` ``(n,)`` from one evaluation of phi."""
    log_phi, grad = nav.log_value_and_gradient(q)
    if Shaping(shaping) is Shaping.LOG:
        grad = log_shaped(grad, log_phi)
    return to_body_frame(grad, q[..., 2]), log_phi


def log_shaped(grad: np.ndarray, log_phi: np.ndarray) -> np.ndarray:
    """Gradient of ``-log(1 - phi)`` from ``grad phi`` and ``log phi``: ``grad phi / (1 - phi)``.

    Args:
        grad: Gradients of phi, shape ``(n, ..., 3)``.
        log_phi: Log of phi at the same configurations, shape ``(n,)`` (one value per row).

    Returns:
        The shaped gradient, shaped like ``grad``; 0 where phi rounds to 1 (outside the free set).
    """
    one_minus = -np.expm1(log_phi)
    one_minus = one_minus.reshape(one_minus.shape + (1,) * (grad.ndim - one_minus.ndim))
    ok = np.broadcast_to(one_minus > 0, grad.shape)
    return np.divide(grad, one_minus, out=np.zeros_like(grad), where=ok)


def to_body_frame(grad: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``R(theta)^T grad`` for world-frame gradients ``(..., 3)`` and headings ``(...)`` (rad)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack(
        [c * grad[..., 0] + s * grad[..., 1], -s * grad[..., 0] + c * grad[..., 1], grad[..., 2]],
        axis=-1,
    )

