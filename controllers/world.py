"""Sphere worlds: a disc workspace with disc obstacles, for a disc-shaped robot (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from controllers.errors import ScenarioError


@dataclass(frozen=True)
class Disc:
    """A closed disc in the plane.

    Attributes:
        center: Centre ``(x, y)`` in m.
        radius: Radius in m, positive.
    """

    center: tuple[float, float]
    radius: float


MAX_OBSTACLES = 10_000
"""Most obstacles a world may have.

Validation is O(m log m) (a KD-tree, :func:`_first_overlaps`): a scenario of 10,000 obstacles
loads in about 0.3 s; but every evaluation of the navigation function and of the clearance costs
one term per obstacle (about 2-5 ms per pose at this count, against 0.1 ms at 100), so a
kinematic run of 2000 control periods takes seconds. The MuJoCo scene takes fewer
(``stickslip_mj.physics.world_scene.MAX_SCENE_OBSTACLES``).
"""

_DENSE = 64  # candidate pairs per obstacle above which the plain blockwise scan is used


def _first_overlaps(centers: np.ndarray, radii: np.ndarray, robot_radius: float) -> np.ndarray:
    """For each obstacle i, the smallest j < i whose inflated disc meets i's, else -1.

    Candidate pairs come from a KD-tree (centres closer than twice the largest inflated radius);
    each is then tested exactly as ``|c_i - c_j| <= r_i + r_j + 2 r_robot``. In a valid world
    each obstacle has a few candidates, so the check is O(m log m); where the candidates are many
    (a world that heavily overlaps) the pairs are scanned in blocks of rows with numpy, stopping
    at the first block with an overlap.

    Args:
        centers: Finite obstacle centres ``(m, 2)``, m.
        radii: Finite physical obstacle radii ``(m,)``, m.
        robot_radius: The robot disc's radius, m (each disc is inflated by it).

    Returns:
        ``(m,)`` ints.
    """
    m = len(centers)
    out = np.full(m, -1, dtype=int)
    if m < 2:
        return out
    reach = 2 * float(radii.max()) + 2 * robot_radius
    if reach < 0:
        return out
    reach = reach * (1 + 1e-9) + 1e-300  # the tree's rounding must not drop a touching pair
    tree = cKDTree(centers)
    if tree.count_neighbors(tree, reach) > _DENSE * m:
        return _first_overlaps_dense(centers, radii, robot_radius)
    pairs = tree.query_pairs(reach, output_type="ndarray")  # (k, 2), i < j
    if len(pairs) == 0:
        return out
    lo, hi = pairs.min(axis=1), pairs.max(axis=1)
    d = centers[hi] - centers[lo]
    hit = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) <= radii[hi] + radii[lo] + 2 * robot_radius
    first = np.full(m, m, dtype=int)
    np.minimum.at(first, hi[hit], lo[hit])
    return np.where(first < m, first, -1)


def _first_overlaps_dense(centers: np.ndarray, radii: np.ndarray, robot_radius: float,
                          block: int = 512) -> np.ndarray:
    """:func:`_first_overlaps` by blocks of rows (j < i), up to the first block with a hit."""
    m = len(centers)
    out = np.full(m, -1, dtype=int)
    x, y = centers[:, 0], centers[:, 1]
    for a in range(0, m, block):
        b = min(a + block, m)
        dx, dy = x[a:b, None] - x[None, :b], y[a:b, None] - y[None, :b]
        gap = np.sqrt(dx**2 + dy**2)
        hit = gap <= radii[a:b, None] + radii[None, :b] + 2 * robot_radius
        hit &= np.tri(b - a, b, a - 1, dtype=bool)  # only j < i
        if hit.any():
            out[a:b] = np.where(hit.any(axis=1), np.argmax(hit, axis=1), -1)
            break  # the first failing obstacle is in this block; validation stops there
    return out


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
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ScenarioError(
                f"{len(self.obstacles)} obstacles are more than the {MAX_OBSTACLES} a world may "
                f"have (the navigation function and the MuJoCo scene grow with their number)"
            )
        c0 = np.asarray(self.workspace.center, dtype=float)
        for i, ob in enumerate(self.obstacles):
            _finite(ob.center, f"obstacles[{i}].center")
            _finite([ob.radius], f"obstacles[{i}].radius")
            if np.shape(ob.center) != (2,):
                raise ScenarioError(f"obstacles[{i}].center must be (x, y), got {ob.center!r}")
        partner = _first_overlaps(self.centers, self.inflated_radii - self.robot_radius,
                                  self.robot_radius)
        for i, ob in enumerate(self.obstacles):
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
            j = int(partner[i])
            if j >= 0:
                other = self.obstacles[j]
                gap = float(np.linalg.norm(ci - np.asarray(other.center, dtype=float)))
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

    def clearance_at(self, x: float, y: float) -> float:
        """:meth:`clearance` of one position in plain floats (for one pose per call), m."""
        cx, cy = self.workspace.center
        gap = self.free_radius - math.hypot(x - cx, y - cy)
        for ob in self.obstacles:
            ox, oy = ob.center
            gap = min(gap, math.hypot(x - ox, y - oy) - (ob.radius + self.robot_radius))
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
