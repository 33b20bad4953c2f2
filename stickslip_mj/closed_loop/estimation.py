"""Pose Kalman filter of Section V: commanded-velocity prediction, camera updates, stop rule."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from controllers import se2_step, wrap_angle
from stickslip_mj.core.errors import UserError


class FilterSettings(Protocol):
    """The filter's settings; the scenario's ``EstimatorSettings`` (frozen) is the one used.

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


def stop_reached(distance: float, stop_distance: float) -> bool:
    """The Section V stop rule: ``distance < stop_distance`` (m); never when stop_distance is 0.

    The closed loop applies it to the pose its controller uses (the estimate, a camera frame or
    the true pose) and the goal's position.
    """
    return stop_distance > 0 and distance < stop_distance


class PoseKalmanFilter:
    """Extended Kalman filter on q = [x, y, theta] (world; m, m, rad).

    Prediction: the exact SE(2) step of the commanded body twist u held for dt,
    ``q+ = q + R(theta) V(omega dt) u dt``. Its Jacobian in q is
    ``F = [[1, 0, -dy], [0, 1, dx], [0, 0, 1]]`` (``(dx, dy)`` the step's translation), the only
    linearisation (in theta). Process noise over dt:
    ``Q = diag(qxy^2, qxy^2, qtheta^2) dt + G diag((r u)^2) G^T dt^2`` with ``G = blkdiag(R, 1)``:
    a random walk for unexplained motion plus an error of ratio ``r`` on each commanded axis held
    over the period (the velocity error of the paper's model (1)). Update: z = q + v, v ~ N(0, Rm),
    with the theta innovation wrapped to [-pi, pi); the covariance update is in Joseph form and
    symmetrised, so it stays symmetric positive definite. theta is kept in [-pi, pi)
    (``controllers.wrap_angle``).

    Started without ``q0``, the filter is not :attr:`ready` until its first measurement, which
    becomes the mean (covariance ``cov0``); until then :meth:`predict` does nothing and
    :attr:`mean` is NaN, and the closed loop holds the robot still, as a real system waits for
    its camera.

    Args:
        settings: the noise densities and stop distance
            (``stickslip_mj.closed_loop.scenario.EstimatorSettings``).
        measurement_cov: the camera's measurement covariance (3, 3), (m^2, m^2, rad^2).
        q0: initial mean (3,), or None: the first measurement.
        cov0: initial covariance (3, 3) (default: ``measurement_cov``, i.e. the mean from a frame).
        rotation_lever: m; a commanded rotation omega adds a translation error of std
            |omega| * rotation_lever to x and y (body frame): the robot need not turn about its
            reference point (the as-built one turns about a point ~1.6 mm away). 0: none.

    Raises:
        UserError: non-finite q0, or a covariance that is not symmetric positive definite.
    """

    def __init__(self, settings: FilterSettings, measurement_cov: np.ndarray, *,
                 q0: np.ndarray | None = None, cov0: np.ndarray | None = None,
                 rotation_lever: float = 0.0):
        self.settings = settings
        self.rotation_lever = float(rotation_lever)
        self.measurement_cov = _spd(measurement_cov, "measurement covariance")
        self._p = _spd(self.measurement_cov if cov0 is None else cov0, "initial covariance")
        self._q = np.full(3, np.nan)
        if q0 is not None:
            self._start(q0)
        self._qc = np.array([settings.process_noise_xy, settings.process_noise_xy,
                             settings.process_noise_theta], float) ** 2

    def _start(self, q0: np.ndarray) -> None:
        q = np.array(q0, float).reshape(3)
        if not np.all(np.isfinite(q)):
            raise UserError(f"initial pose must be 3 finite numbers, got {list(q0)!r}")
        q[2] = float(wrap_angle(q[2]))
        self._q = q

    @property
    def ready(self) -> bool:
        """Whether the filter has a mean (from ``q0`` or its first measurement)."""
        return not np.isnan(self._q[0])

    @property
    def mean(self) -> np.ndarray:
        """Estimated [x, y, theta] (3,), a copy; NaN until :attr:`ready`."""
        return self._q.copy()

    @property
    def cov(self) -> np.ndarray:
        """Estimate covariance (3, 3), a copy."""
        return self._p.copy()

    def predict(self, u_body: np.ndarray, dt: float) -> None:
        """Advance by holding the commanded body twist ``u_body`` (3,) for ``dt`` s.

        Does nothing before :attr:`ready` (the loop holds the robot still until then).
        """
        if not self.ready:
            return
        u = np.asarray(u_body, float).reshape(3)
        q = se2_step(self._q[None], u[None], dt)[0]
        d = q - self._q
        f = np.array([[1.0, 0.0, -d[1]], [0.0, 1.0, d[0]], [0.0, 0.0, 1.0]])
        c, s = math.cos(self._q[2]), math.sin(self._q[2])
        g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        sv = (self.settings.velocity_noise_ratio * np.abs(u)) ** 2
        sv[:2] += (abs(u[2]) * self.rotation_lever) ** 2
        q_proc = np.diag(self._qc * dt) + (g * sv) @ g.T * dt**2
        q[2] = float(wrap_angle(q[2]))
        self._q = q
        p = f @ self._p @ f.T + q_proc
        self._p = 0.5 * (p + p.T)

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a camera measurement [x, y, theta] (3,); None (a dropout) is skipped.

        The first measurement of a filter started without ``q0`` becomes its mean.
        """
        if z is None:
            return
        if not self.ready:
            self._start(z)
            return
        y = np.asarray(z, float).reshape(3) - self._q
        y[2] = float(wrap_angle(y[2]))
        s = self._p + self.measurement_cov
        k = np.linalg.solve(s, self._p).T  # P S^-1 (P and S symmetric)
        self._q = self._q + k @ y
        self._q[2] = float(wrap_angle(self._q[2]))
        a = np.eye(3) - k
        p = a @ self._p @ a.T + k @ self.measurement_cov @ k.T
        self._p = 0.5 * (p + p.T)


def steady_state_ratio(process_var: float, measurement_var: float) -> float:
    """Filtered over raw error std for a scalar random walk measured every step.

    With per-frame process variance Q and measurement variance R, the steady prior variance is
    ``P- = (Q + sqrt(Q^2 + 4 Q R))/2`` and the posterior ``P+ = P- R/(P- + R)``; returns
    ``sqrt(P+/R)``.
    """
    q, r = float(process_var), float(measurement_var)
    prior = 0.5 * (q + math.sqrt(q * q + 4 * q * r))
    return math.sqrt(prior / (prior + r))


class FrictionLimitedPrediction:
    """A pose filter whose prediction follows the robot's speed-up, not the command's jump.

    Friction is the only horizontal force on the robot, so after a command raises the speed of
    an axis the body reaches it at most at mu*g (1.5 m/s^2: 19 ms to 28 mm/s, two control
    periods). A filter predicting with the commanded velocity runs ahead of the body after every
    axis switch of the favoured law (measured: 480 um between two camera frames) and then trusts
    that over the camera. Here each axis's predicted speed rises towards the request at most at
    mu*g (theta: mu*g / leg radius) and falls to it at once (a stopped sawtooth leaves the feet
    stuck, which stops the body within the 4.5 ms body-on-legs period).

    Args:
        estimator: the filter it feeds (a :class:`PoseKalmanFilter`).
        acceleration: mu*g, m/s^2, the largest horizontal acceleration friction gives.
        leg_radius: m, turns the acceleration into the angular one (rad/s^2).
    """

    def __init__(self, estimator: PoseKalmanFilter, acceleration: float, leg_radius: float):
        self.estimator = estimator
        self.a_max = np.array([acceleration, acceleration, acceleration / leg_radius])
        self.v = np.zeros(3)

    def predict(self, u_body: np.ndarray, dt: float) -> None:
        """Advance with the friction-limited velocity for ``dt`` s (mean over the step)."""
        u = np.asarray(u_body, float)
        up = (u * self.v >= 0) & (np.abs(u) > np.abs(self.v))  # speeding up (from rest too)
        start = np.where(up, self.v, u)
        end = np.where(up, np.sign(u) * np.minimum(np.abs(u), np.abs(self.v) + self.a_max * dt),
                       u)
        # Mean speed over the step of a ramp from `start` to `end` that then holds.
        ramp = np.where(up & (self.a_max > 0), np.abs(end - start) / self.a_max, 0.0)
        mean = np.where(ramp > 0, (start + end) / 2 * ramp / dt + end * (1 - ramp / dt), end)
        self.estimator.predict(mean, dt)
        self.v = end

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a measurement (None: a dropout)."""
        self.estimator.update(z)

    @property
    def ready(self) -> bool:
        """Whether the filter has a mean (see :attr:`PoseKalmanFilter.ready`)."""
        return self.estimator.ready

    @property
    def mean(self) -> np.ndarray:
        """The estimated pose [x, y, theta]; NaN until :attr:`ready`."""
        return self.estimator.mean


def make_estimator(settings, camera) -> PoseKalmanFilter | None:
    """The estimator of a scenario's ``[estimator]`` table, or None for kind "none".

    The filter starts from the camera's first frame (it is not ready before it), with the
    camera's covariance as its initial covariance: the true start is not given to it.

    Args:
        settings: ``stickslip_mj.closed_loop.scenario.EstimatorSettings``.
        camera: the camera; its ``covariance`` is the measurement covariance.

    Raises:
        UserError: unknown kind.
    """
    if settings.kind == "none":
        return None
    if settings.kind != "kalman":
        raise UserError(f"estimator kind must be 'none' or 'kalman', got {settings.kind!r}")
    return PoseKalmanFilter(settings, camera.covariance)


def _spd(a: np.ndarray, what: str) -> np.ndarray:
    m = np.array(a, float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)) or not np.allclose(m, m.T):
        raise UserError(f"{what} must be a finite symmetric 3 x 3 matrix")
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        raise UserError(f"{what} must be positive definite") from None
    return 0.5 * (m + m.T)
