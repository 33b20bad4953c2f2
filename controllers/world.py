"""Sphere worlds: a disc workspace with disc obstacles, for a disc-shaped robot (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class ScenarioError(ValueError):
    """A world or scenario that cannot be used; the message is one line naming the element."""


@dataclass(frozen=True)
class Disc:
    """A closed disc in the plane.

    Attributes:
        center: Centre ``(x, y)`` in m.
        radius: Radius in m, positive.
    """

    center: tuple[float, float]
    radius: float


def _finite(values: object, what: str) -> None:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{what} must be finite numbers, got {np.asarray(values).tolist()}")


@dataclass(frozen=True)
class SphereWorld:
    """A Rimon-Koditschek sphere world in the plane for a robot over-approximated by a disc.

    The robot's reference point lives in the configuration-space free set: inside the workspace
    shrunk by ``robot_radius`` and outside every obstacle inflated by ``robot_radius``. The
    constructor validates the world and raises :class:`ScenarioError` naming the first bad element.

    Attributes:
        workspace: The physical workspace disc (m).
        obstacles: Physical obstacle discs (m).
        robot_radius: Radius of the disc over-approximating the robot (m), >= 0.
    """

    workspace: Disc
    obstacles: tuple[Disc, ...]
    robot_radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        _finite(self.workspace.center, "workspace.center")
        _finite([self.workspace.radius], "workspace.radius")
        _finite([self.robot_radius], "robot.radius")
        if self.workspace.radius <= 0:
            raise ScenarioError(f"workspace.radius must be > 0 m, got {self.workspace.radius}")
        if self.robot_radius < 0:
            raise ScenarioError(f"robot.radius must be >= 0 m, got {self.robot_radius}")
        if self.free_radius <= 0:
            raise ScenarioError(
                f"robot.radius {self.robot_radius} m leaves no room in workspace.radius "
                f"{self.workspace.radius} m"
            )
        c0 = np.asarray(self.workspace.center, dtype=float)
        for i, ob in enumerate(self.obstacles):
            _finite(ob.center, f"obstacles[{i}].center")
            _finite([ob.radius], f"obstacles[{i}].radius")
            if ob.radius <= 0:
                raise ScenarioError(f"obstacles[{i}].radius must be > 0 m, got {ob.radius}")
            ci = np.asarray(ob.center, dtype=float)
            reach = float(np.linalg.norm(ci - c0)) + ob.radius + self.robot_radius
            if reach >= self.free_radius:
                raise ScenarioError(
                    f"obstacles[{i}] (center {list(ob.center)}, radius {ob.radius} m) inflated by "
                    f"the robot radius {self.robot_radius} m touches the shrunk workspace "
                    f"boundary; move it inwards or make it smaller"
                )
            for j in range(i):
                other = self.obstacles[j]
                gap = float(np.linalg.norm(ci - np.asarray(other.center, dtype=float)))
                if gap <= ob.radius + other.radius + 2 * self.robot_radius:
                    raise ScenarioError(
                        f"obstacles[{i}] and obstacles[{j}] overlap once inflated by the robot "
                        f"radius {self.robot_radius} m (centres {gap:.6g} m apart, need > "
                        f"{ob.radius + other.radius + 2 * self.robot_radius:.6g} m)"
                    )

    @property
    def free_radius(self) -> float:
        """Radius of the workspace shrunk by the robot radius (m)."""
        return self.workspace.radius - self.robot_radius

    @property
    def centers(self) -> np.ndarray:
        """Obstacle centres, shape ``(m, 2)`` in m."""
        return np.asarray([ob.center for ob in self.obstacles], dtype=float).reshape(-1, 2)

    @property
    def inflated_radii(self) -> np.ndarray:
        """Obstacle radii inflated by the robot radius, shape ``(m,)`` in m."""
        return np.asarray([ob.radius for ob in self.obstacles], dtype=float) + self.robot_radius

    def clearance(self, p: np.ndarray) -> np.ndarray:
        """Gap between the robot disc and the nearest obstacle or boundary (physical radii).

        Args:
            p: Reference-point positions, shape ``(2,)`` or ``(n, 2)`` in m.

        Returns:
            Clearance in m, shape ``()`` or ``(n,)``; negative means the robot disc overlaps.
        """
        p = np.asarray(p, dtype=float)
        c0 = np.asarray(self.workspace.center, dtype=float)
        gap = self.free_radius - np.linalg.norm(p - c0, axis=-1)
        if self.obstacles:
            d = np.linalg.norm(p[..., None, :] - self.centers, axis=-1) - self.inflated_radii
            gap = np.minimum(gap, d.min(axis=-1))
        return gap

    def is_free(self, p: np.ndarray) -> np.ndarray:
        """Whether the robot disc at ``p`` (shape ``(2,)`` or ``(n, 2)``, m) touches nothing."""
        return self.clearance(p) > 0

    def check_pose(self, q: object, what: str) -> np.ndarray:
        """Validate a pose ``[x, y, theta]`` (m, m, rad) as free; return it as a ``(3,)`` array.

        Raises:
            ScenarioError: Wrong length, non-finite, or the robot disc is not free there.
        """
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.shape != (3,):
            raise ScenarioError(f"{what} must be [x, y, theta], got {np.asarray(q).tolist()}")
        _finite(arr, what)
        gap = float(self.clearance(arr[:2]))
        if gap <= 0:
            raise ScenarioError(
                f"{what} {arr.tolist()} is not free: the robot disc of radius "
                f"{self.robot_radius} m overlaps an obstacle or the boundary by {-gap:.6g} m"
            )
        return arr

    def sample_free(self, rng: np.random.Generator, n: int, *, margin: float = 0.0) -> np.ndarray:
        """Uniform random free positions with clearance above ``margin`` (m), shape ``(n, 2)``."""
        out = np.empty((0, 2))
        c0 = np.asarray(self.workspace.center, dtype=float)
        while len(out) < n:
            r = self.free_radius * np.sqrt(rng.random(4 * n))
            a = 2 * math.pi * rng.random(4 * n)
            p = c0 + np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
            out = np.concatenate([out, p[self.clearance(p) > margin]])
        return out[:n]


def random_world(
    rng: np.random.Generator,
    *,
    n_obstacles: int = 3,
    workspace_radius: float = 0.06,
    robot_radius: float = 0.012,
    obstacle_radius: tuple[float, float] = (0.004, 0.008),
    min_gap: float = 0.002,
) -> SphereWorld:
    """A random valid sphere world by rejection sampling (for tests and benchmarks).

    Args:
        rng: Random generator (the only source of randomness).
        n_obstacles: Number of obstacles.
        workspace_radius: Workspace radius (m), centred at the origin.
        robot_radius: Robot disc radius (m).
        obstacle_radius: Range ``(low, high)`` of physical obstacle radii (m).
        min_gap: Smallest free gap (m) kept between inflated obstacles and the shrunk boundary.

    Returns:
        A world that passes validation with at least ``min_gap`` to spare.
    """
    free = workspace_radius - robot_radius
    for _ in range(10_000):
        obs: list[Disc] = []
        for _ in range(n_obstacles):
            for _ in range(1_000):
                r = float(rng.uniform(*obstacle_radius))
                reach = free - r - robot_radius - min_gap
                if reach <= 0:
                    continue
                rad = reach * math.sqrt(float(rng.random()))
                ang = 2 * math.pi * float(rng.random())
                c = (rad * math.cos(ang), rad * math.sin(ang))
                if all(
                    math.dist(c, o.center) > r + o.radius + 2 * robot_radius + min_gap for o in obs
                ):
                    obs.append(Disc(c, r))
                    break
            else:
                break
        if len(obs) == n_obstacles:
            return SphereWorld(Disc((0.0, 0.0), workspace_radius), tuple(obs), robot_radius)
    raise ScenarioError(f"could not place {n_obstacles} obstacles; make them smaller")
