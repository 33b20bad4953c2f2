"""The paper's kinematic simulation: models (1)/(2) under a sampled-data (zero-order hold) law."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers.errors import ScenarioError
from controllers.laws import Controller
from controllers.navigation import NavigationFunction
from controllers.se2 import se2_step, wrap_angle
from controllers.velocity_error import ErrorFunction, ErrorModel, as_error_model
from controllers.world import SphereWorld

REACH_DISTANCE = 1e-4
"""Distance (m) used for ``time_to_100um_s``: the 100 um stop radius of the paper's experiment."""


class NavigationResult(Protocol):
    """What both models' results offer to analysis and plots: one run at the control instants.

    :class:`KinematicResult` (models (1)/(2)) and ``stickslip_mj``'s ``LoopResult`` (the
    physics) both satisfy it.
    """

    @property
    def t(self) -> np.ndarray:
        """Control instants ``(n,)``, s."""
        ...

    @property
    def pose(self) -> np.ndarray:
        """True pose ``(n, 3)`` (m, m, rad; theta continuous)."""
        ...

    @property
    def u(self) -> np.ndarray:
        """Requested body velocity held from each instant ``(n, 3)``, m/s, m/s, rad/s."""
        ...

    @property
    def direction(self) -> np.ndarray:
        """Favoured axis per instant ``(n,)``: 0 x, 1 y, 2 theta, -1 whole space."""
        ...

    @property
    def distance(self) -> np.ndarray:
        """Distance of the reference point to the goal ``(n,)``, m."""
        ...


@dataclass(frozen=True)
class KinematicResult:
    """One simulated run, sampled at the control instants.

    Attributes:
        t: Times (s), shape ``(n,)``.
        pose: Poses ``(n, 3)`` (m, m, rad; theta continuous, not wrapped).
        u: Requested body velocity held over ``[t_i, t_i+1)``, shape ``(n, 3)``; last row is the
            command at the final pose.
        error: Velocity error drawn for the same interval ``(n, 3)`` (body frame, SI).
        direction: Favoured axis per sample ``(n,)``: 0 x, 1 y, 2 theta, -1 whole space.
        distance: ``|p - p_goal|`` (m), shape ``(n,)``.
        clearance: Gap between the robot disc and the nearest physical obstacle or boundary (m).
        final_distance_m: Distance to the goal at the end (m).
        final_heading_error_rad: Wrapped heading error at the end (rad).
        min_clearance_m: Smallest clearance over the run (m).
        time_to_100um_s: First time the distance is <= 100 um, or None.
        collided: Whether the robot disc touched an obstacle or the boundary (the run stops there).
        dt: Control period and integration step (s).
        seed: Seed of the error draws.
    """

    t: np.ndarray
    pose: np.ndarray
    u: np.ndarray
    error: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    clearance: np.ndarray
    final_distance_m: float
    final_heading_error_rad: float
    min_clearance_m: float
    time_to_100um_s: float | None
    collided: bool
    dt: float
    seed: int | None

    def summary(self) -> dict[str, object]:
        """The summary numbers as a JSON-ready dict."""
        return {
            "final_distance_m": self.final_distance_m,
            "final_heading_error_rad": self.final_heading_error_rad,
            "min_clearance_m": self.min_clearance_m,
            "time_to_100um_s": self.time_to_100um_s,
            "collided": self.collided,
            "duration_s": float(self.t[-1]),
            "steps": int(len(self.t) - 1),
            "dt_s": self.dt,
            "seed": self.seed,
        }


MAX_STEPS = 10_000_000
"""Most control periods a kinematic run may have.

:func:`simulate` records 10 numbers per period (pose, command and error, 3 floats each, and the
favoured axis), :data:`BYTES_PER_STEP` bytes: 0.8 GB at this count.
"""
BYTES_PER_STEP = 80


def step_count(dt: float, t_end: float, *, dt_name: str = "dt", t_end_name: str = "t_end"
               ) -> int:
    """Control periods of a run of ``t_end`` seconds at period ``dt`` (``round(t_end / dt)``).

    Args:
        dt: Control period, s, finite and > 0.
        t_end: Duration, s, finite and >= 0.
        dt_name: Name of ``dt`` in messages (e.g. ``"controller.dt"``).
        t_end_name: Name of ``t_end`` in messages.

    Raises:
        ScenarioError: A value out of range, or more than :data:`MAX_STEPS` periods (the message
            gives the memory the run would need).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ScenarioError(f"{dt_name} must be > 0 s, got {dt}")
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ScenarioError(f"{t_end_name} must be >= 0 s, got {t_end}")
    ratio = t_end / dt
    if not ratio <= MAX_STEPS + 0.5:
        size = "more than can be counted" if math.isinf(ratio) else \
            f"{ratio:.3g} periods, {ratio * BYTES_PER_STEP / 1e9:.3g} GB"
        raise ScenarioError(
            f"{t_end_name} = {t_end:g} s at {dt_name} = {dt:g} s is too long a run ({size}); "
            f"the limit is {MAX_STEPS:,} periods ({MAX_STEPS * BYTES_PER_STEP / 1e9:g} GB)")
    return int(round(ratio))


def simulate(
    world: SphereWorld,
    nav: NavigationFunction,
    controller: Controller,
    error_model: ErrorModel | ErrorFunction | None = None,
    *,
    q0: np.ndarray,
    dt: float = 0.01,
    t_end: float = 20.0,
    seed: int | None = 0,
    stop_distance: float | None = None,
) -> KinematicResult:
    """Simulate one run of model (2) (favoured law) or model (1) (whole-space law).

    Both models read ``q' = R(theta) (u + e(u))``; for the favoured law ``u = u o sigma_j`` has
    one non-zero entry, which is model (2). The law is sampled every ``dt`` and held (zero-order
    hold) with one error draw per interval; the pose is advanced exactly (:func:`se2_step`), so
    ``dt`` is the control period and the only time discretisation. The run stops at ``t_end``,
    at the first sample where the robot disc touches an obstacle or the boundary, or (with
    ``stop_distance``) at the first sample within that distance of the goal; up to there a
    stopped run is the full run's, bit for bit.

    Args:
        world: The sphere world (for clearance).
        nav: The navigation function (for the goal).
        controller: A :class:`~controllers.laws.FavouredController` or
            :class:`~controllers.laws.WholeSpaceController` (any :class:`Controller`); the
            favoured axis of the previous sample is passed as ``previous`` (hysteresis).
        error_model: An :class:`ErrorModel`, a deterministic callable ``e(u)``, or None (no error).
        q0: Start pose ``(3,)`` (m, m, rad).
        dt: Control period (s).
        t_end: Duration (s).
        seed: Seed of the :class:`numpy.random.Generator`; equal seeds give identical runs.
        stop_distance: Stop once the distance to the goal is at most this (m); None: never.

    Returns:
        The sampled trajectory and its summary.
    """
    steps = step_count(dt, t_end)
    err = as_error_model(error_model)
    rng = np.random.default_rng(seed)
    q = np.empty((steps + 1, 3))
    u = np.zeros((steps + 1, 3))
    e = np.zeros((steps + 1, 3))
    direction = np.empty(steps + 1, dtype=int)
    q[0] = np.asarray(q0, dtype=float).reshape(3)
    n = steps
    collided = False
    for i in range(steps + 1):
        cmd, j = controller.commands(q[i : i + 1], direction[i - 1 : i] if i else None)
        u[i], direction[i] = cmd[0], j[0]
        if world.clearance(q[i, :2]) <= 0:
            collided, n = True, i
            break
        if i == steps or (stop_distance is not None
                          and np.linalg.norm(q[i, :2] - nav.goal[:2]) <= stop_distance):
            n = i
            break
        e[i] = err.sample(cmd, rng)[0]
        q[i + 1] = se2_step(q[i : i + 1], cmd + e[i : i + 1], dt)[0]
    sl = slice(0, n + 1)
    t = np.arange(n + 1) * dt
    dist = np.linalg.norm(q[sl, :2] - nav.goal[:2], axis=1)
    clear = np.asarray(world.clearance(q[sl, :2]))
    hit = np.flatnonzero(dist <= REACH_DISTANCE)
    return KinematicResult(
        t=t,
        pose=q[sl],
        u=u[sl],
        error=e[sl],
        direction=direction[sl],
        distance=dist,
        clearance=clear,
        final_distance_m=float(dist[-1]),
        final_heading_error_rad=float(wrap_angle(q[n, 2] - nav.goal[2])),
        min_clearance_m=float(clear.min()),
        time_to_100um_s=float(t[hit[0]]) if hit.size else None,
        collided=collided,
        dt=dt,
        seed=seed,
    )


@dataclass(frozen=True)
class BatchResult:
    """Many runs at once (no trajectory kept).

    Attributes:
        q_final: Final poses ``(n, 3)``.
        reached: Within ``tol_distance`` and ``tol_heading`` of the goal at the end ``(n,)``.
        time_to_goal: First time each run met the tolerances (s), NaN if never ``(n,)``.
        collided: Whether each run touched an obstacle or the boundary ``(n,)`` (frozen there).
        min_clearance: Smallest clearance of each run (m) ``(n,)``.
        t_end: Time simulated (s).
    """

    q_final: np.ndarray
    reached: np.ndarray
    time_to_goal: np.ndarray
    collided: np.ndarray
    min_clearance: np.ndarray
    t_end: float


def simulate_batch(
    world: SphereWorld,
    nav: NavigationFunction,
    controller: Controller,
    error_model: ErrorModel | ErrorFunction | None = None,
    *,
    q0: np.ndarray,
    dt: float = 0.01,
    t_end: float = 20.0,
    seed: int | None = 0,
    tol_distance: float = REACH_DISTANCE,
    tol_heading: float = 1e-2,
) -> BatchResult:
    """Simulate all starts ``q0`` of shape ``(n, 3)`` together, as :func:`simulate` does one.

    Stops early once every run has met the tolerances or collided.
    """
    steps = step_count(dt, t_end)
    err = as_error_model(error_model)
    rng = np.random.default_rng(seed)
    q = np.array(q0, dtype=float).reshape(-1, 3)
    n = len(q)
    collided = np.zeros(n, dtype=bool)
    t_goal = np.full(n, np.nan)
    min_clear = np.full(n, np.inf)
    t = 0.0
    previous = None
    for i in range(steps + 1):
        t = i * dt
        clear = world.clearance(q[:, :2])
        min_clear = np.minimum(min_clear, clear)
        collided |= clear <= 0
        near = (np.linalg.norm(q[:, :2] - nav.goal[:2], axis=1) <= tol_distance) & (
            np.abs(wrap_angle(q[:, 2] - nav.goal[2])) <= tol_heading
        )
        t_goal = np.where(np.isnan(t_goal) & near, t, t_goal)
        if i == steps or np.all(near | collided):
            break
        u, previous = controller.commands(q, previous)
        e = err.sample(u, rng)
        moved = se2_step(q, u + e, dt)
        q = np.where(collided[:, None], q, moved)
    reached = (np.linalg.norm(q[:, :2] - nav.goal[:2], axis=1) <= tol_distance) & (
        np.abs(wrap_angle(q[:, 2] - nav.goal[2])) <= tol_heading
    )
    return BatchResult(q, reached, t_goal, collided, min_clear, t)
