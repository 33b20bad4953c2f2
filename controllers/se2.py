"""Planar rigid motion: the one angle wrap and the exact SE(2) step of a held body twist."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to ``[-pi, pi)``."""
    return (np.asarray(a, dtype=float) + math.pi) % (2 * math.pi) - math.pi


def se2_step(q: np.ndarray, twist: np.ndarray, h: float) -> np.ndarray:
    """Exact pose after holding a body-frame twist for ``h`` seconds.

    Model (1)/(2) read ``q' = R(theta) (u + e)``; with ``u + e`` constant in the body frame the
    solution is the SE(2) exponential, so the step has no integration error at all.

    Args:
        q: Poses ``(n, 3)`` (m, m, rad).
        twist: Body velocities ``(n, 3)`` (m/s, m/s, rad/s).
        h: Hold time (s).

    Returns:
        New poses ``(n, 3)``; theta is not wrapped (it stays continuous).
    """
    phi = twist[:, 2] * h
    a = np.sinc(phi / math.pi)  # sin(phi)/phi
    b = 0.5 * phi * np.sinc(phi / (2 * math.pi)) ** 2  # (1 - cos(phi))/phi
    dxb = h * (a * twist[:, 0] - b * twist[:, 1])
    dyb = h * (b * twist[:, 0] + a * twist[:, 1])
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    return np.stack([q[:, 0] + c * dxb - s * dyb, q[:, 1] + s * dxb + c * dyb, q[:, 2] + phi], 1)
