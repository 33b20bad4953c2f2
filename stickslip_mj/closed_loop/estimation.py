"""Pose Kalman filter of Section V: commanded-velocity prediction, camera updates, stop rule."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from stickslip_mj.errors import UserError


class FilterSettings(Protocol):
    """The filter's settings; ``controllers.EstimatorSettings`` (frozen) is the one used.

    Attributes:
        process_noise_xy: m/sqrt(s), random-walk density of x and y (motion not explained by u).
        process_noise_theta: rad/sqrt(s), likewise for theta.
        velocity_noise_ratio: std of each body velocity's error as a share of |u_i|.
        stop_distance: m, the stop rule's threshold on the estimated distance (0: never stop).
    """

    process_noise_xy: float
    process_noise_theta: float
    velocity_noise_ratio: float
    stop_distance: float


def wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi], rad."""
    w = math.remainder(float(a), 2 * math.pi)
    return math.pi if w == -math.pi else w


def stop_reached(distance: float, stop_distance: float) -> bool:
    """The Section V stop rule: ``distance < stop_distance`` (m); never when stop_distance is 0."""
    return stop_distance > 0 and distance < stop_distance


def se2_increment(theta: float, u_body: np.ndarray, dt: float) -> np.ndarray:
    """World-frame change [dx, dy, dtheta] (3,) of holding body twist ``u_body`` (3,) for ``dt``.

    The exact SE(2) exponential (the same step as ``controllers.se2_step``), so the prediction
    adds no integration error to the zero-order hold.
    """
    ux, uy, w = (float(v) for v in u_body)
    phi = w * dt
    a = np.sinc(phi / math.pi)  # sin(phi)/phi
    b = 0.5 * phi * np.sinc(phi / (2 * math.pi)) ** 2  # (1 - cos(phi))/phi
    dxb, dyb = dt * (a * ux - b * uy), dt * (b * ux + a * uy)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * dxb - s * dyb, s * dxb + c * dyb, phi])


class PoseKalmanFilter:
    """Extended Kalman filter on q = [x, y, theta] (world; m, m, rad).

    Prediction: the exact SE(2) step of the commanded body twist u held for dt,
    ``q+ = q + R(theta) V(omega dt) u dt``. Its Jacobian in q is
    ``F = [[1, 0, -dy], [0, 1, dx], [0, 0, 1]]`` (``(dx, dy)`` the step's translation), the only
    linearisation (in theta). Process noise over dt:
    ``Q = diag(qxy^2, qxy^2, qtheta^2) dt + G diag((r u)^2) G^T dt^2`` with ``G = blkdiag(R, 1)``:
    a random walk for unexplained motion plus an error of ratio ``r`` on each commanded axis held
    over the period (the velocity error of the paper's model (1)). Update: z = q + v, v ~ N(0, Rm),
    with the theta innovation wrapped to (-pi, pi]; the covariance update is in Joseph form and
    symmetrised, so it stays symmetric positive definite. theta is kept in (-pi, pi].

    Args:
        settings: the noise densities and stop distance (``controllers.EstimatorSettings``).
        measurement_cov: the camera's measurement covariance (3, 3), (m^2, m^2, rad^2).
        q0: initial mean (3,).
        cov0: initial covariance (3, 3) (default: ``measurement_cov``, i.e. q0 from a frame).
        rotation_lever: m; a commanded rotation omega adds a translation error of std
            |omega| * rotation_lever to x and y (body frame): the robot need not turn about its
            reference point (the as-built one turns about a point ~1.6 mm away). 0: none.

    Raises:
        UserError: non-finite q0, or a covariance that is not symmetric positive definite.
    """

    def __init__(self, settings: FilterSettings, measurement_cov: np.ndarray, *,
                 q0: np.ndarray, cov0: np.ndarray | None = None, rotation_lever: float = 0.0):
        self.settings = settings
        self.rotation_lever = float(rotation_lever)
        self.measurement_cov = _spd(measurement_cov, "measurement covariance")
        q = np.array(q0, float).reshape(3)
        if not np.all(np.isfinite(q)):
            raise UserError(f"initial pose must be 3 finite numbers, got {list(q0)!r}")
        q[2] = wrap(q[2])
        self._q = q
        self._p = _spd(self.measurement_cov if cov0 is None else cov0, "initial covariance")
        self._qc = np.array([settings.process_noise_xy, settings.process_noise_xy,
                             settings.process_noise_theta], float) ** 2

    @property
    def mean(self) -> np.ndarray:
        """Estimated [x, y, theta] (3,), a copy."""
        return self._q.copy()

    @property
    def cov(self) -> np.ndarray:
        """Estimate covariance (3, 3), a copy."""
        return self._p.copy()

    def predict(self, u_body: np.ndarray, dt: float) -> None:
        """Advance by holding the commanded body twist ``u_body`` (3,) for ``dt`` s."""
        u = np.asarray(u_body, float).reshape(3)
        d = se2_increment(self._q[2], u, dt)
        f = np.array([[1.0, 0.0, -d[1]], [0.0, 1.0, d[0]], [0.0, 0.0, 1.0]])
        c, s = math.cos(self._q[2]), math.sin(self._q[2])
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        sv = (self.settings.velocity_noise_ratio * np.abs(u)) ** 2
        sv[:2] += (abs(u[2]) * self.rotation_lever) ** 2
        q_proc = np.diag(self._qc * dt) + (g * sv) @ g.T * dt**2
        self._q = self._q + d
        self._q[2] = wrap(self._q[2])
        p = f @ self._p @ f.T + q_proc
        self._p = 0.5 * (p + p.T)

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a camera measurement [x, y, theta] (3,); None (a dropout) is skipped."""
        if z is None:
            return
        y = np.asarray(z, float).reshape(3) - self._q
        y[2] = wrap(y[2])
        s = self._p + self.measurement_cov
        k = np.linalg.solve(s, self._p).T  # P S^-1 (P and S symmetric)
        self._q = self._q + k @ y
        self._q[2] = wrap(self._q[2])
        a = np.eye(3) - k
        p = a @ self._p @ a.T + k @ self.measurement_cov @ k.T
        self._p = 0.5 * (p + p.T)

    def distance_to(self, goal: np.ndarray) -> float:
        """Estimated distance from the goal's position (goal (2,) or (3,)), m."""
        g = np.asarray(goal, float)
        return float(math.hypot(self._q[0] - g[0], self._q[1] - g[1]))

    def should_stop(self, goal: np.ndarray) -> bool:
        """The stop rule on the estimate: ``distance_to(goal) < settings.stop_distance``."""
        return stop_reached(self.distance_to(goal), self.settings.stop_distance)


def steady_state_ratio(process_var: float, measurement_var: float) -> float:
    """Filtered over raw error std for a scalar random walk measured every step.

    With per-frame process variance Q and measurement variance R, the steady prior variance is
    ``P- = (Q + sqrt(Q^2 + 4 Q R))/2`` and the posterior ``P+ = P- R/(P- + R)``; returns
    ``sqrt(P+/R)``.
    """
    q, r = float(process_var), float(measurement_var)
    prior = 0.5 * (q + math.sqrt(q * q + 4 * q * r))
    return math.sqrt(prior / (prior + r))


def make_estimator(settings, camera, q0: np.ndarray) -> PoseKalmanFilter | None:
    """The estimator of a scenario's ``[estimator]`` table, or None for kind "none".

    Args:
        settings: ``controllers.EstimatorSettings``.
        camera: the camera (its ``covariance`` is the measurement covariance), or None: then the
            filter runs on predictions alone with a nominal 1 mm / 0.1 rad measurement covariance
            that is never used.
        q0: initial pose (3,), e.g. the first camera frame or the scenario's start.

    Raises:
        UserError: unknown kind.
    """
    if settings.kind == "none":
        return None
    if settings.kind != "kalman":
        raise UserError(f"estimator kind must be 'none' or 'kalman', got {settings.kind!r}")
    cov = camera.covariance if camera is not None else np.diag([1e-6, 1e-6, 1e-2])
    return PoseKalmanFilter(settings, cov, q0=q0)


def _spd(a: np.ndarray, what: str) -> np.ndarray:
    m = np.array(a, float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)) or not np.allclose(m, m.T):
        raise UserError(f"{what} must be a finite symmetric 3 x 3 matrix")
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        raise UserError(f"{what} must be positive definite") from None
    return 0.5 * (m + m.T)
