"""Planar rigid motion: the one angle wrap and the exact SE(2) step of a held body twist.

:func:`se2_step` steps many poses (numpy); :func:`se2_step_one` is the same closed form for one
pose in plain floats, for callers that step one pose per call (the environment's surrogate tier),
where numpy's per-call cost is most of the work.
"""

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


def se2_step_one(x: float, y: float, theta: float, vx: float, vy: float, omega: float,
                 h: float) -> tuple[float, float, float]:
    """:func:`se2_step` for one pose ``(x, y, theta)`` and twist ``(vx, vy, omega)``, floats.

    The same closed form: ``sin(phi)/phi`` and ``(1 - cos(phi))/phi`` with ``phi = omega h``,
    written as ``sin(phi)/phi`` and ``phi/2 (sin(phi/2)/(phi/2))^2`` as :func:`se2_step` writes
    them with ``np.sinc`` (1 and 0 at phi = 0), so they agree to rounding.
    """
    phi = omega * h
    if phi == 0.0:
        a, b = 1.0, 0.0
    else:
        a = math.sin(phi) / phi
        half = 0.5 * phi
        b = half * (math.sin(half) / half) ** 2
    dxb = h * (a * vx - b * vy)
    dyb = h * (b * vx + a * vy)
    c, s = math.cos(theta), math.sin(theta)
    return x + c * dxb - s * dyb, y + s * dxb + c * dyb, theta + phi
