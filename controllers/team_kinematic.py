"""A team's kinematic run: :func:`controllers.kinematic.run` for N robots, and its result."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controllers.errors import ScenarioError
from controllers.kinematic import REACH_DISTANCE, ErrorSpec, Sampled, run, setup
from controllers.laws import Controller
from controllers.navigation import TeamNavigationFunction
from controllers.se2 import wrap_angle


@dataclass(frozen=True)
class RobotTrack:
    """One robot's part of a multi-robot run (satisfies :class:`~controllers.NavigationResult`).

    Attributes:
        t: Control instants ``(n,)`` (s).
        pose: Poses ``(n, 3)`` (m, m, rad; theta continuous).
        u: Requested body velocity held from each instant ``(n, 3)``.
        direction: Favoured axis per instant ``(n,)`` (-1 whole space).
        distance: Distance to this robot's goal ``(n,)`` (m).
        goal: This robot's goal ``(3,)``.
    """

    t: np.ndarray
    pose: np.ndarray
    u: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    goal: np.ndarray


@dataclass(frozen=True)
class MultiKinematicResult(Sampled):
    """One simulated multi-robot run, sampled at the control instants.

    Attributes:
        t: Times ``(n,)`` (s).
        pose: Poses ``(n, N, 3)`` (m, m, rad; theta continuous).
        u: Requested body velocities held over ``[t_i, t_i+1)`` ``(n, N, 3)``; the last row is
            the command at the final configuration.
        error: Velocity errors drawn for the same intervals ``(n, N, 3)`` (body frames, SI).
        direction: Favoured axis ``(n, N)``: 0 x, 1 y, 2 theta, -1 whole space.
        distance: Distance of each robot to its goal ``(n, N)`` (m).
        clearance: Gap of each robot disc to the nearest obstacle or the boundary ``(n, N)`` (m).
        pairwise_clearance: Gap between the discs of each pair ``(n, P)`` (m), pairs as in
            :attr:`pairs`.
        pairs: Robot index pairs ``(P, 2)``.
        goals: Goal poses ``(N, 3)``.
        final_distance_m: Each robot's distance to its goal at the end ``(N,)`` (m).
        final_heading_error_rad: Each robot's wrapped heading error at the end ``(N,)`` (rad).
        min_clearance_m: Each robot's smallest gap over the run to anything: obstacle, boundary
            or another robot ``(N,)`` (m).
        min_pairwise_clearance_m: Smallest robot-robot gap over the run (m); None for one robot.
        time_to_100um_s: Per robot, the first time its distance is <= 100 um, or None.
        collided: Per robot, whether its disc touched an obstacle, the boundary or another robot
            at the last sample ``(N,)`` (the run stops there).
        dt: Control period and integration step (s).
        seed: Seed of the error draws.
    """

    pairwise_clearance: np.ndarray
    pairs: np.ndarray
    goals: np.ndarray
    final_distance_m: np.ndarray
    final_heading_error_rad: np.ndarray
    min_clearance_m: np.ndarray
    min_pairwise_clearance_m: float | None
    time_to_100um_s: tuple[float | None, ...]
    collided: np.ndarray
    dt: float
    seed: int | None

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return self.pose.shape[1]

    @property
    def any_collided(self) -> bool:
        """True if any robot collided."""
        return bool(np.any(self.collided))

    def robot(self, i: int) -> RobotTrack:
        """Robot ``i``'s trajectory as a single-robot :class:`RobotTrack`."""
        return RobotTrack(
            self.t, self.pose[:, i], self.u[:, i], self.direction[:, i], self.distance[:, i],
            self.goals[i],
        )

    def summary(self) -> dict[str, object]:
        """The summary numbers as a JSON-ready dict (one object per robot under ``robots``)."""
        robots = [
            {
                "final_distance_m": float(self.final_distance_m[i]),
                "final_heading_error_rad": float(self.final_heading_error_rad[i]),
                "time_to_100um_s": self.time_to_100um_s[i],
                "collided": bool(self.collided[i]),
                "min_clearance_m": float(self.min_clearance_m[i]),
            }
            for i in range(self.n_robots)
        ]
        return {
            "robots": robots,
            "min_pairwise_clearance_m": self.min_pairwise_clearance_m,
            "collided": self.any_collided,
            "duration_s": float(self.t[-1]),
            "steps": int(len(self.t) - 1),
            "dt_s": self.dt,
            "seed": self.seed,
        }


def _error_models(error_model: ErrorSpec | Sequence[ErrorSpec], n: int) -> list[ErrorSpec]:
    """One error for all robots, or one per robot (the same object N times counts as one)."""
    if isinstance(error_model, (list, tuple)):
        if len(error_model) != n:
            raise ScenarioError(
                f"error models: give one or one per robot ({n}), got {len(error_model)}"
            )
        if all(e is error_model[0] for e in error_model):
            return [error_model[0]]
        return list(error_model)
    return [error_model]


def simulate_multi(
    nav: TeamNavigationFunction,
    controller: Controller,
    error_model: ErrorSpec | Sequence[ErrorSpec] = None,
    *,
    q0: np.ndarray,
    dt: float = 0.01,
    t_end: float = 20.0,
    seed: int | None = 0,
    stop_distance: float | None = REACH_DISTANCE,
) -> MultiKinematicResult:
    """Simulate N robots under one central law, each by model (1)/(2) with its own error.

    The loop is :func:`controllers.kinematic.run`, the one robot's: every control instant the
    central law maps the configuration to N body twists, robot i's error is drawn for its own
    command (robots in index order, from one generator), and every robot is advanced by the
    exact SE(2) step over ``dt`` (zero-order hold). The run stops at ``t_end``, at the first
    sample where a robot disc touches an obstacle, the boundary or another robot, or when every
    robot is within ``stop_distance`` of its goal.

    Args:
        nav: The team's navigation function (its world and goals).
        controller: A :class:`~controllers.laws.Controller` of the team; the axes of the
            previous instant are passed as ``previous`` (hysteresis).
        error_model: One error for all robots or a sequence of N: :class:`ErrorModel` (e.g. a
            :class:`~controllers.PaperError` with that robot's limits), a deterministic ``e(u)``,
            or None. One model is called once per instant with all N rows ``(N, 3)``; a
            sequence calls robot i's model with its row ``(1, 3)``, in index order.
        q0: Start poses ``(N, 3)`` (m, m, rad), a free configuration.
        dt: Control period (s).
        t_end: Duration (s).
        seed: Seed of the one :class:`numpy.random.Generator`; equal seeds give identical runs.
        stop_distance: Stop when every robot is this close to its goal (m); None: never.

    Returns:
        The sampled run and its summary.

    Raises:
        ScenarioError: Starts that are not a free configuration, a wrong number of errors, or
            a period, duration or stop distance out of range.
    """
    world = nav.world
    n = world.n_robots
    start = world.check_configuration(q0, "start")
    if stop_distance is not None and not (math.isfinite(stop_distance) and stop_distance >= 0):
        raise ScenarioError(f"stop_distance must be >= 0 m or None, got {stop_distance}")
    steps, errs, rng = setup(dt, t_end, seed, *_error_models(error_model, n))
    s = run(controller, errs, rng, q0=start, goals=nav.goals, clearance=world.clearance,
            pairwise=world.pairwise_clearance, team=True, dt=dt, steps=steps,
            stop_distance=stop_distance)
    pairs = world.pairs
    t = np.arange(len(s.pose)) * dt
    distance = np.linalg.norm(s.pose[..., :2] - nav.goals[:, :2], axis=2)
    # A robot's gap to anything: its own obstacle gap, and every pair it belongs to.
    gap = s.clearance.copy()
    for p, (a, b) in enumerate(pairs):
        gap[:, a] = np.minimum(gap[:, a], s.pairwise[:, p])
        gap[:, b] = np.minimum(gap[:, b], s.pairwise[:, p])
    reach = []
    for r in range(n):
        hit = np.flatnonzero(distance[:, r] <= REACH_DISTANCE)
        reach.append(float(t[hit[0]]) if hit.size else None)
    return MultiKinematicResult(
        t=t,
        pose=s.pose,
        u=s.u,
        error=s.error,
        direction=s.direction,
        distance=distance,
        clearance=s.clearance,
        pairwise_clearance=s.pairwise,
        pairs=pairs,
        goals=nav.goals,
        final_distance_m=distance[-1].copy(),
        final_heading_error_rad=wrap_angle(s.pose[-1, :, 2] - nav.goals[:, 2]),
        min_clearance_m=gap.min(axis=0),
        min_pairwise_clearance_m=float(s.pairwise.min()) if len(pairs) else None,
        time_to_100um_s=tuple(reach),
        collided=gap[-1] <= 0,
        dt=dt,
        seed=seed,
    )
