"""The paper's kinematic simulation: models (1)/(2) under a sampled-data (zero-order hold) law."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from controllers.errors import ScenarioError
from controllers.laws import Controller
from controllers.navigation import NavigationFunction
from controllers.se2 import se2_step, wrap_angle
from controllers.velocity_error import ErrorFunction, ErrorModel, as_error_model
from controllers.world import SphereWorld

ErrorSpec = ErrorModel | ErrorFunction | None
"""One robot's error: an :class:`ErrorModel`, a deterministic ``e(u)``, or None (no error)."""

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
class Sampled:
    """The arrays every kinematic run records at its control instants (one robot or a team).

    Shapes are one robot's (:class:`KinematicResult`); a team's
    (:class:`~controllers.team_kinematic.MultiKinematicResult`) have a robot axis after the
    first.
    """

    t: np.ndarray
    pose: np.ndarray
    u: np.ndarray
    error: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    clearance: np.ndarray


@dataclass(frozen=True)
class KinematicResult(Sampled):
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


def setup(dt: float, t_end: float, seed: int | None, *errors: ErrorSpec
          ) -> tuple[int, list[ErrorModel], np.random.Generator]:
    """A run's periods (:func:`step_count`), its error models and its one generator."""
    return step_count(dt, t_end), [as_error_model(e) for e in errors], \
        np.random.default_rng(seed)


@dataclass(frozen=True)
class Samples:
    """What :func:`run` records at the control instants, up to and with the last.

    Attributes:
        pose, u, error: ``(n, N, 3)`` (m, m, rad; m/s, m/s, rad/s).
        direction: ``(n, N)``.
        clearance: Each robot's gap to the obstacles and the boundary ``(n, N)`` (m).
        pairwise: Each pair's gap ``(n, P)`` (m).
        collided: Whether the run stopped at a touch.
    """

    pose: np.ndarray
    u: np.ndarray
    error: np.ndarray
    direction: np.ndarray
    clearance: np.ndarray
    pairwise: np.ndarray
    collided: bool


def run(controller: Controller, errs: list[ErrorModel], rng: np.random.Generator, *,
        q0: np.ndarray, goals: np.ndarray, clearance: Any, pairwise: Any, team: bool,
        dt: float, steps: int, stop_distance: float | None) -> Samples:
    """The one kinematic loop of N >= 1 robots: models (1)/(2) under a zero-order-hold law.

    Every control instant the law maps the configuration ``(N, 3)`` to N body twists (a team's
    controller sees ``(1, N, 3)``, one robot's its pose ``(1, 3)``), robot i's error is drawn
    for its own command (robots in index order, from one generator; one model in ``errs`` is
    called once with all N rows), and every robot is advanced by the exact SE(2) step over
    ``dt``. The run stops at ``steps``, at the first instant where a robot touches an obstacle,
    the boundary (``clearance``) or another robot (``pairwise``), or (with ``stop_distance``)
    when every robot is that close to its goal; up to there a stopped run is the full run's,
    bit for bit.
    """
    n = len(goals)
    q = np.empty((steps + 1, n, 3))
    u = np.zeros((steps + 1, n, 3))
    e = np.zeros((steps + 1, n, 3))
    direction = np.empty((steps + 1, n), dtype=int)
    clear = np.empty((steps + 1, n))
    pclear = np.empty((steps + 1, n * (n - 1) // 2))
    q[0] = q0
    last, collided = steps, False
    for i in range(steps + 1):
        cmd, j = controller.commands(q[i][None] if team else q[i],
                                     direction[i - 1] if i else None)
        u[i], direction[i] = cmd.reshape(n, 3), j.reshape(n)
        clear[i] = clearance(q[i, :, :2])
        pclear[i] = pairwise(q[i, :, :2])
        if np.any(clear[i] <= 0) or np.any(pclear[i] <= 0):
            last, collided = i, True
            break
        # one robot: the norm of its (2,) offset, as simulate always took it
        dist = np.linalg.norm(q[i, :, :2] - goals[:, :2], axis=1) if team else \
            np.array([np.linalg.norm(q[i, 0, :2] - goals[0, :2])])
        if i == steps or (stop_distance is not None and bool(np.all(dist <= stop_distance))):
            last = i
            break
        if len(errs) == 1:  # one model: one call for all rows (PaperError: the same draws)
            e[i] = errs[0].sample(u[i], rng)
        else:
            for r in range(n):
                e[i, r] = errs[r].sample(u[i, r : r + 1], rng)[0]
        q[i + 1] = se2_step(q[i], u[i] + e[i], dt)
    sl = slice(0, last + 1)
    return Samples(q[sl], u[sl], e[sl], direction[sl], clear[sl], pclear[sl], collided)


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
    one non-zero entry, which is model (2). This is :func:`run` for a team of one (the team's
    is :func:`controllers.team_kinematic.simulate_multi`): the law is sampled every ``dt`` and
    held (zero-order hold) with one error draw per interval; the pose is advanced exactly
    (:func:`se2_step`), so ``dt`` is the control period and the only time discretisation. The
    run stops at ``t_end``, at the first sample where the robot disc touches an obstacle or the
    boundary, or (with ``stop_distance``) at the first sample within that distance of the
    goal; up to there a stopped run is the full run's, bit for bit.

    Args:
        world: The sphere world (for clearance).
        nav: The navigation function (for the goal).
        controller: A :class:`~controllers.central.FavouredController` or
            :class:`~controllers.central.WholeSpaceController` (any :class:`Controller`); the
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
    steps, errs, rng = setup(dt, t_end, seed, error_model)
    s = run(controller, errs, rng, q0=np.asarray(q0, dtype=float).reshape(1, 3),
            goals=nav.goal[None], clearance=world.clearance, pairwise=_no_pairs, team=False,
            dt=dt, steps=steps, stop_distance=stop_distance)
    q = s.pose[:, 0]
    t = np.arange(len(q)) * dt
    dist = np.linalg.norm(q[:, :2] - nav.goal[:2], axis=1)
    clear = s.clearance[:, 0]
    hit = np.flatnonzero(dist <= REACH_DISTANCE)
    return KinematicResult(
        t=t,
        pose=q,
        u=s.u[:, 0],
        error=s.error[:, 0],
        direction=s.direction[:, 0],
        distance=dist,
        clearance=clear,
        final_distance_m=float(dist[-1]),
        final_heading_error_rad=float(wrap_angle(q[-1, 2] - nav.goal[2])),
        min_clearance_m=float(clear.min()),
        time_to_100um_s=float(t[hit[0]]) if hit.size else None,
        collided=s.collided,
        dt=dt,
        seed=seed,
    )


def _no_pairs(p: np.ndarray) -> np.ndarray:
    return np.empty(0)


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
    steps, (err,), rng = setup(dt, t_end, seed, error_model)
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
