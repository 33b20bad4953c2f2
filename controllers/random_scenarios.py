"""Random scenarios as a new user writes them: a workspace, obstacles, starts and goals only.

No ``[navigation]`` or ``[controller]`` table: every setting is the default. The generator is
seeded (``numpy.random.default_rng(seed)`` is its only source of randomness) and returns the
parsed-TOML dict that :func:`controllers.scenario_from_dict` (one robot) or
:func:`controllers.scenario_from_dict` (``[[robots]]``) reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.team_world import MultiRobotWorld
from controllers.world import random_world


@dataclass(frozen=True)
class RandomScenarioSpec:
    """What :func:`random_scenario` draws from (SI units).

    Attributes:
        n_robots: Robots (1: a ``[robot]`` table, more: ``[[robots]]``).
        n_obstacles: ``(low, high)``, inclusive; drawn uniformly.
        workspace_radius: m, centred at the origin.
        robot_radius: m, every robot (the physics' 14 mm disc by default).
        obstacle_radius: ``(low, high)`` of the physical obstacle radii, m.
        min_gap: m, free gap kept between inflated obstacles and the shrunk boundary.
        pose_margin: m, clearance of every start and goal to obstacles and the boundary.
        min_travel: m, smallest start-goal distance per robot.
    """

    n_robots: int = 1
    n_obstacles: tuple[int, int] = (1, 5)
    workspace_radius: float = 0.08
    robot_radius: float = 0.014
    obstacle_radius: tuple[float, float] = (0.003, 0.008)
    min_gap: float = 0.002
    pose_margin: float = 0.001
    min_travel: float = 0.02


ONE_ROBOT = RandomScenarioSpec()
"""The benchmark's one-robot worlds: 1-5 obstacles of 3-8 mm, a 14 mm robot, 80 mm workspace."""
TEAM = RandomScenarioSpec(n_robots=3, n_obstacles=(2, 2), obstacle_radius=(0.004, 0.006))
"""The benchmark's team worlds: three 14 mm robots and two obstacles."""


def random_scenario(seed: int, spec: RandomScenarioSpec = ONE_ROBOT) -> dict[str, Any]:
    """A random valid scenario (parsed TOML) with default settings.

    Obstacles come from :func:`controllers.world.random_world`; starts and goals are uniform
    free positions (robots' discs apart by ``pose_margin``) with uniform headings, each goal at
    least ``min_travel`` from its start. Headings are in ``[-pi, pi)``.
    """
    rng = np.random.default_rng(seed)
    n_obs = int(rng.integers(spec.n_obstacles[0], spec.n_obstacles[1] + 1))
    world = random_world(rng, n_obstacles=n_obs, workspace_radius=spec.workspace_radius,
                         robot_radius=spec.robot_radius, obstacle_radius=spec.obstacle_radius,
                         min_gap=spec.min_gap)
    n = spec.n_robots
    team = MultiRobotWorld(world.workspace, world.obstacles, (spec.robot_radius,) * n)
    for _ in range(10_000):
        s, g = (team.sample_free(rng, 1, margin=spec.pose_margin)[0] for _ in range(2))
        if np.all(np.linalg.norm(s - g, axis=1) >= spec.min_travel):
            break
    else:  # pragma: no cover - the default specs place poses in a few draws
        raise RuntimeError("could not place starts and goals; relax the spec")
    heads = rng.uniform(-math.pi, math.pi, (2, n))
    robots = [{"radius": spec.robot_radius,
               "start": [float(s[i, 0]), float(s[i, 1]), float(heads[0, i])],
               "goal": [float(g[i, 0]), float(g[i, 1]), float(heads[1, i])]} for i in range(n)]
    data: dict[str, Any] = {
        "workspace": {"center": [0.0, 0.0], "radius": spec.workspace_radius},
        "obstacles": [{"center": list(o.center), "radius": o.radius} for o in world.obstacles],
    }
    if n == 1:
        data["robot"] = robots[0]
    else:
        data["robots"] = robots
    return data
