"""A sphere world shared by N disc robots, each seeing it through its own inflated world."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.errors import ScenarioError
from controllers.world import Disc, SphereWorld


def robot_pairs(n: int) -> np.ndarray:
    """The pairs ``(i, j)``, ``i < j``, of ``n`` robots in row-major order, shape ``(P, 2)``."""
    i, j = np.triu_indices(n, k=1)
    return np.stack([i, j], axis=1).astype(int)


@dataclass(frozen=True)
class MultiRobotWorld:
    """A sphere world shared by N disc robots, each with its own radius.

    Each robot sees the world through its own configuration-space sphere world (obstacles and
    boundary inflated by its radius), which must be valid on its own (:class:`SphereWorld`). The
    constructor raises :class:`ScenarioError` naming the first bad element.

    Attributes:
        workspace: The physical workspace disc (m).
        obstacles: Physical obstacle discs (m).
        radii: Robot disc radii ``(N,)`` (m), each > 0.
        worlds: Robot i's :class:`SphereWorld` (derived).
        pairs: Robot pairs ``(P, 2)``, ``P = N (N - 1) / 2`` (derived, :func:`robot_pairs`).
        contact_distances: ``r_i + r_j`` per pair ``(P,)`` (m): closer centres overlap (derived).
    """

    workspace: Disc
    obstacles: tuple[Disc, ...]
    radii: tuple[float, ...]
    worlds: tuple[SphereWorld, ...] = field(init=False, repr=False, compare=False)
    pairs: np.ndarray = field(init=False, repr=False, compare=False)
    contact_distances: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        SphereWorld(self.workspace, (), 0.0)  # validates the workspace alone
        raw = np.asarray(self.radii, dtype=float).reshape(-1)
        if raw.size == 0:
            raise ScenarioError("robots: at least one robot is needed, got none")
        radii = tuple(float(r) for r in raw)
        object.__setattr__(self, "radii", radii)
        big_r = float(self.workspace.radius)
        for i, r in enumerate(radii):
            if not (math.isfinite(r) and r > 0):
                raise ScenarioError(f"robots[{i}].radius must be a finite number > 0 m, got {r}")
            if r >= big_r:
                raise ScenarioError(
                    f"robots[{i}].radius {r} m leaves no room in workspace.radius {big_r} m"
                )
        worlds = []
        for i, r in enumerate(radii):
            try:
                worlds.append(SphereWorld(self.workspace, self.obstacles, r))
            except ScenarioError as err:
                raise ScenarioError(f"robots[{i}] (radius {r} m): {err}") from None
        object.__setattr__(self, "worlds", tuple(worlds))
        pairs = robot_pairs(len(radii))
        r = np.asarray(radii)
        object.__setattr__(self, "pairs", pairs)
        object.__setattr__(self, "contact_distances", r[pairs[:, 0]] + r[pairs[:, 1]])
        # Discs that do not overlap cover at most the workspace's area (packing density < 1).
        area = sum(r**2 for r in radii) + sum(ob.radius**2 for ob in self.obstacles)
        if area >= big_r**2:
            raise ScenarioError(
                f"robots: {len(radii)} robots of radii {list(radii)} m and the obstacles cover "
                f"more area than workspace.radius {big_r} m holds; use fewer or smaller robots"
            )

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return len(self.radii)

    @property
    def radius_array(self) -> np.ndarray:
        """Robot radii ``(N,)`` (m)."""
        return np.asarray(self.radii, dtype=float)

    @property
    def free_radius(self) -> float:
        """``rho = R_0 - min_i r_i`` (m), the length every term is normalised by."""
        return self.workspace.radius - min(self.radii)

    def clearance(self, p: np.ndarray) -> np.ndarray:
        """Gap of each robot disc to the nearest obstacle or the boundary.

        Args:
            p: Reference points ``(..., N, 2)`` (m).

        Returns:
            Clearances ``(..., N)`` (m); negative means that robot overlaps.
        """
        p = np.asarray(p, dtype=float)
        return np.stack([w.clearance(p[..., i, :]) for i, w in enumerate(self.worlds)], axis=-1)

    def pairwise_clearance(self, p: np.ndarray) -> np.ndarray:
        """Gap between each pair of robot discs, ``|p_i - p_j| - (r_i + r_j)``.

        Args:
            p: Reference points ``(..., N, 2)`` (m).

        Returns:
            Gaps ``(..., P)`` (m) in the order of :attr:`pairs`; negative means overlap.
        """
        p = np.asarray(p, dtype=float)
        pr = self.pairs
        d = np.linalg.norm(p[..., pr[:, 0], :] - p[..., pr[:, 1], :], axis=-1)
        return d - self.contact_distances

    def check_configuration(self, q: object, what: str) -> np.ndarray:
        """Validate N poses as a free configuration; return them as an ``(N, 3)`` array.

        Args:
            q: Poses ``[[x, y, theta], ...]`` (m, m, rad), one per robot.
            what: The field's name in messages (``"start"``, ``"goal"``).

        Raises:
            ScenarioError: Wrong shape, non-finite, a robot not free, or two robots overlapping.
        """
        arr = np.array(q, dtype=float)  # a copy: the checked poses are written into it
        n = self.n_robots
        if arr.shape != (n, 3):
            raise ScenarioError(
                f"robots[*].{what} must be {n} poses [x, y, theta], got shape {list(arr.shape)}"
            )
        for i, w in enumerate(self.worlds):
            arr[i] = w.check_pose(arr[i], f"robots[{i}].{what}")
        gaps = self.pairwise_clearance(arr[:, :2])
        for (i, j), gap, need in zip(self.pairs, gaps, self.contact_distances, strict=True):
            if gap <= 0:
                if np.array_equal(arr[i, :2], arr[j, :2]):
                    raise ScenarioError(
                        f"robots[{j}].{what} {arr[j].tolist()} has the same position as "
                        f"robots[{i}].{what}; give each robot its own {what}"
                    )
                raise ScenarioError(
                    f"robots[{j}].{what} {arr[j].tolist()} overlaps robots[{i}].{what} "
                    f"{arr[i].tolist()}: centres {gap + need:.6g} m apart, need > {need:.6g} m "
                    f"(the sum of their radii)"
                )
        return arr

    def sample_free(self, rng: np.random.Generator, n: int, *, margin: float = 0.0) -> np.ndarray:
        """Uniform random free configurations, every gap above ``margin`` (m), ``(n, N, 2)``.

        Raises:
            ScenarioError: Rejection sampling found fewer than ``n`` in 1000 rounds.
        """
        out = np.empty((0, self.n_robots, 2))
        for _ in range(1000):
            p = np.stack([w.sample_free(rng, 4 * n, margin=margin) for w in self.worlds], axis=1)
            ok = np.all(self.pairwise_clearance(p) > margin, axis=-1)
            out = np.concatenate([out, p[ok]])
            if len(out) >= n:
                return out[:n]
        raise ScenarioError(
            f"robots: found only {len(out)} of {n} free configurations with margin {margin} m; "
            f"the robots barely fit"
        )
