"""Scenario files (TOML): the world, start and goal, and settings with defaults (see docs)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.central import FavouredController, WholeSpaceController
from controllers.directions import PHYSICS, HalfDirections, axes, half_directions
from controllers.errors import ScenarioError
from controllers.kinematic import step_count
from controllers.laws import Argmax, Saturation
from controllers.line_search import LineSearch
from controllers.navcheck import (
    AUTO,
    NavigationCheck,
    check_k_bound,
    k_max,
    resolve_k,
    start_requests,
)
from controllers.navigation import NavigationFunction, TeamNavigationFunction
from controllers.scenario_settings import (
    CONTROLLERS,
    DEFAULTS,
    MAX_HEADING_LENGTH,
    NAVIGATION_KINDS,
    PAPER_DEFAULTS,
    TRANSFORMATION,
    ControllerSettings,
    ErrorSettings,
    NavigationSettings,
    SimulationSettings,
)
from controllers.shaping import Shaping
from controllers.step_bound import StepBound
from controllers.team_world import MultiRobotWorld
from controllers.toml_tables import (
    number,
    only_keys,
    read_toml,
    settings,
    short_repr,
    table,
    vector,
    workspace_and_obstacles,
)
from controllers.transformation import TransformationNavigation
from controllers.velocity_error import PaperError, Spread
from controllers.world import SphereWorld


@dataclass(frozen=True)
class Robot:
    """One robot of a scenario: its disc and its start and goal poses, free in the world.

    Attributes:
        radius: Disc radius (m).
        start: Start pose ``(3,)`` (m, m, rad).
        goal: Goal pose ``(3,)`` (m, m, rad).
    """

    radius: float
    start: np.ndarray
    goal: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A validated scenario of N >= 1 robots under one central controller.

    A ``[robot]`` table is a team of one, as is a single ``[[robots]]`` table: one robot runs
    through its sphere world (:class:`~controllers.world.SphereWorld`) and
    :class:`~controllers.navigation.NavigationFunction`, bit for bit as it always has; a team
    of N >= 2 through its shared world (:class:`~controllers.team_world.MultiRobotWorld`) and
    :class:`~controllers.navigation.TeamNavigationFunction`. The settings tables apply to every
    robot (one ``u_max``, ``a``, shaping and control period for the team, one error model).

    Attributes:
        world: One robot's sphere world, or the world the team shares (its radii the robots').
        robots: The robots, in table order.
        navigation: Navigation settings (k and heading length for every robot).
        controller: Controller settings.
        simulation: Simulation settings.
        error: Error-model settings.
        name: A label (the file stem).
    """

    world: SphereWorld | MultiRobotWorld
    robots: tuple[Robot, ...]
    navigation: NavigationSettings = field(default_factory=NavigationSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    error: ErrorSettings = field(default_factory=ErrorSettings)
    name: str = "scenario"

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return len(self.robots)

    @property
    def is_team(self) -> bool:
        """True for N >= 2 robots (a team of one runs as one robot)."""
        return self.n_robots > 1

    @property
    def starts(self) -> np.ndarray:
        """Start poses ``(N, 3)`` (m, m, rad)."""
        return np.stack([r.start for r in self.robots])

    @property
    def goals(self) -> np.ndarray:
        """Goal poses ``(N, 3)`` (m, m, rad)."""
        return np.stack([r.goal for r in self.robots])

    @property
    def start(self) -> np.ndarray:
        """One robot's start ``(3,)``; a team's is :attr:`starts`."""
        return self._one().start

    @property
    def goal(self) -> np.ndarray:
        """One robot's goal ``(3,)``; a team's is :attr:`goals`."""
        return self._one().goal

    def moved(self, *, start: object = None, goal: object = None) -> Scenario:
        """This one robot's scenario with another start and/or goal ``(3,)``, checked free.

        Raises:
            ScenarioError: A team (give each robot's pose in its table), or a pose not free.
        """
        r = self._one()
        start = r.start if start is None else self.world.check_pose(start, "robot.start")
        goal = r.goal if goal is None else self.world.check_pose(goal, "robot.goal")
        return dataclasses.replace(self, robots=(Robot(r.radius, start, goal),))

    def _one(self) -> Robot:
        if self.is_team:
            raise ScenarioError(f"scenario {self.name!r} has {self.n_robots} robots: read its "
                                f"starts and goals, not one start and goal")
        return self.robots[0]

    def navigation_function(self) -> NavigationFunction | TransformationNavigation | \
            TeamNavigationFunction:
        """The navigation function for this world and the goals.

        With a given k, that k (unchecked: :meth:`checked_navigation` checks it); with
        ``k = "auto"``, the k the check picks.
        """
        if self.navigation.kind == TRANSFORMATION:
            return self.transformation()
        if self.navigation.k == AUTO:
            return self.checked_navigation()[0]
        return self.with_k(float(self.navigation.k))

    def transformation(self) -> TransformationNavigation:
        """One robot's k-free function (``kind = "transformation"``; a team has none)."""
        return TransformationNavigation(self.world, self.goal, self.navigation.heading_length)

    def with_k(self, k: float) -> NavigationFunction | TeamNavigationFunction:
        """The Rimon-Koditschek function of this world and the goals with exponent ``k``."""
        if self.is_team:
            return TeamNavigationFunction(self.world, self.goals, k,
                                          self.navigation.heading_length)
        return NavigationFunction(self.world, self.goal, k, self.navigation.heading_length)

    def checked_navigation(self) -> tuple[Any, NavigationCheck]:
        """The function a run uses and its verdict, checked once per scenario object.

        Raises:
            ScenarioError: A given k leaves a spurious minimum (one line naming the smallest
                k that passes); see :func:`controllers.navcheck.resolve_k`.
        """
        stand_in = None if self.is_team else axes()
        return _checked(self, self.starts if self.is_team else self.start, lambda nav: {
            kind: (lambda kind=kind: self.make_controller(kind, nav,
                                                          physics_directions=stand_in))
            for kind in CONTROLLERS})

    def make_controller(
        self, kind: str, nav: Any = None, *, physics_directions: HalfDirections | None = None,
    ) -> FavouredController | WholeSpaceController:
        """The law ``"favoured"`` or ``"whole-space"`` with the configured limits.

        ``physics_directions`` is the set ``directions = "physics"`` names (the physics layer's
        shipped favoured set); without it that keyword is refused.

        Raises:
            ScenarioError: ``kind`` is not one of :data:`CONTROLLERS`.
        """
        nav = nav or self.navigation_function()
        # The transformation's barrier is thinner than a step: its sampled law is bounded by
        # the clearance (controllers.step_bound); the Rimon-Koditschek law is the paper's.
        bound = StepBound(self.world, self.controller.dt, self.error_model()) \
            if isinstance(nav, TransformationNavigation) else None
        return _law(self.controller, kind, nav, physics_directions, bound)

    def error_model(self) -> PaperError:
        """The Section IV error model with the configured constants (the same for each robot)."""
        e = self.error
        return PaperError(
            np.asarray(self.controller.u_max), e.c_fav, e.c_mix, e.floor, Spread(e.spread)
        )


def _law(c: ControllerSettings, kind: str, nav: Any, physics_directions: HalfDirections | None,
         bound: StepBound | None) -> FavouredController | WholeSpaceController:
    """The law ``kind`` of the ``[controller]`` settings, for one robot or a team alike.

    ``physics_directions`` is the set ``directions = "physics"`` names (the physics layer's
    shipped favoured set); without it that keyword is refused.
    """
    search = LineSearch(c.dt) if c.line_search else None
    if kind == "favoured":
        dirs = c.directions
        if dirs == PHYSICS and physics_directions is not None:
            dirs = physics_directions
        return FavouredController(
            nav, np.asarray(c.u_max), c.a, Argmax(c.argmax), Shaping(c.shaping),
            directions=half_directions(
                list(dirs) if isinstance(dirs, tuple) else dirs, "controller.directions"),
            saturation=Saturation(c.saturation), step_bound=bound, line_search=search,
        )
    if kind == "whole-space":
        return WholeSpaceController(nav, np.asarray(c.u_max), c.a, Shaping(c.shaping),
                                    Saturation(c.saturation), step_bound=bound,
                                    line_search=search)
    raise ScenarioError(f"controller must be one of {', '.join(CONTROLLERS)}, got {kind!r}")


def _checked(scen: Scenario, start: np.ndarray,
             laws: Any) -> tuple[Any, NavigationCheck]:
    """:meth:`Scenario.checked_navigation`: resolve and check once, kept on the object."""
    cached = scen.__dict__.get("_checked_navigation")
    if cached is None and scen.navigation.kind == TRANSFORMATION:
        nav = scen.transformation()  # type: ignore[union-attr]  (one robot: load refuses teams)
        verdict = NavigationCheck(TRANSFORMATION, None, "none", True, "construction")
    elif cached is None:
        k = scen.navigation.k
        base = scen.with_k(4.0 if k == AUTO else float(k))
        nav, verdict = resolve_k(base, k, start, k_bound(scen))
    if cached is None:
        verdict = dataclasses.replace(verdict, start_request=start_requests(
            laws(nav), start, np.asarray(scen.controller.u_max)))
        cached = (nav, verdict)
        object.__setattr__(scen, "_checked_navigation", cached)  # frozen: a cache, not a field
    return cached


MAX_ROBOTS = 10
"""``[[robots]]`` holds at most this many robots: MiCRoN's largest team (5-10 robots on one
plate). The central function has ``N (N - 1) / 2`` pair factors and its k check searches 2N
positions, so a far larger team is no scenario this code was measured on."""

TABLES = ("workspace", "obstacles", "robot", "robots", "navigation", "controller", "simulation",
          "error")
"""The tables this half reads; another layer may read more (``extensions``). Loaded alone
(``extensions=None``, the default) a scenario's other tables are passed over, so every shipped
scenario loads without ``stickslip_mj``; the physics layer names its own tables and the tables
neither layer reads are refused there (``stickslip_mj.closed_loop.scenario``).

``[robot]`` (one robot) or ``[[robots]]`` (one table per robot) make a :class:`Scenario`; a
file gives one of the two."""

ROBOT_KEYS = ("radius", "start", "goal")
"""The keys of ``[robot]`` and of each ``[[robots]]`` table this half reads."""


def scenario_from_dict(data: dict[str, Any], *, name: str = "scenario",
                       extensions: tuple[str, ...] | None = None,
                       robot_keys: tuple[str, ...] | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML: ``[robot]`` or ``[[robots]]``.

    ``[robot]`` (or each ``[[robots]]`` table) gives ``radius`` (m), ``start`` and ``goal``
    ``[x, y, theta]`` (m, m, rad). A team's world and poses are validated by
    :class:`~controllers.MultiRobotWorld` (overlapping or coincident starts or goals, a pose
    that is not free, robots that cannot fit).

    Args:
        data: The parsed TOML.
        name: A label.
        extensions: Further tables a caller reads and validates itself (e.g. ``stickslip_mj``'s
            ``[physics]``, ``[camera]``, ``[estimator]``): skipped here, and every other unknown
            table refused. None (the default, this package alone): every table it does not
            read is passed over (:data:`TABLES`).
        robot_keys: Further keys of each ``[[robots]]`` table a caller reads itself (e.g. the
            physics' ``preset`` and ``seed``): skipped here, every other key refused. None (the
            default, alone): the keys it does not read are passed over.

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    _check_tables(data, extensions)
    if "robot" in data and "robots" in data:
        raise ScenarioError("give either [robot] (one robot) or [[robots]] (several), not both")
    table(data, "workspace", True)  # a missing [workspace] is named before [robot]
    if "robots" in data:
        world, robots = _team(data, robot_keys)
    else:
        robot = only_keys(table(data, "robot", True), ROBOT_KEYS, "robot")
        workspace, discs = workspace_and_obstacles(data)
        world = SphereWorld(workspace, discs, number(robot, "radius", "robot"))
        robots = (Robot(world.robot_radius,
                        world.check_pose(vector(robot, "start", "robot", 3), "robot.start"),
                        world.check_pose(vector(robot, "goal", "robot", 3), "robot.goal")),)
    scen = Scenario(world=world, robots=robots, **_settings(data), name=name)
    _check_settings(scen, world.free_radius)
    if scen.is_team and scen.navigation.kind == TRANSFORMATION:
        raise ScenarioError("navigation.kind = \"transformation\" is for one robot: this "
                            "package has no navigation transformation of the 2N-dimensional "
                            "team configuration space; give kind = \"rimon-koditschek\"")
    if scen.is_team and scen.controller.directions == PHYSICS:
        raise ScenarioError("controller.directions = \"physics\" is one robot's (the favoured "
                            "set of its preset's shipped whole-space map); a team takes one set "
                            "for every robot: give \"axes\" or a list of directions")
    # Build the objects once so every setting is checked here, at the boundary. The physics'
    # favoured set is not known here (stickslip_mj resolves and checks it); the axes stand in.
    nav = scen.transformation() if scen.navigation.kind == TRANSFORMATION else \
        scen.with_k(_stand_in_k(scen))
    stand_in = axes() if scen.controller.directions == PHYSICS else None
    for kind in CONTROLLERS:
        scen.make_controller(kind, nav, physics_directions=stand_in)
    scen.error_model()
    return scen


def _team(data: dict[str, Any], robot_keys: tuple[str, ...] | None
          ) -> tuple[SphereWorld | MultiRobotWorld, tuple[Robot, ...]]:
    """The ``[[robots]]`` tables: the world and the robots (one table: one robot's world)."""
    robots = data["robots"]
    if not isinstance(robots, list) or not all(isinstance(r, dict) for r in robots):
        raise ScenarioError(f"robots = {short_repr(robots)} must be an array of tables "
                            f"[[robots]] (or give one [robot] table)")
    if not robots:
        raise ScenarioError("robots = []: at least one [[robots]] table is needed, got none "
                            "(or give one [robot] table)")
    if len(robots) > MAX_ROBOTS:
        raise ScenarioError(f"{len(robots)} robots are more than the {MAX_ROBOTS} a scenario "
                            f"may have")
    if robot_keys is not None:
        for i, r in enumerate(robots):
            only_keys(r, ROBOT_KEYS + tuple(robot_keys), f"robots[{i}]")
    radii = tuple(number(r, "radius", f"robots[{i}]") for i, r in enumerate(robots))
    starts = [vector(r, "start", f"robots[{i}]", 3) for i, r in enumerate(robots)]
    goals = [vector(r, "goal", f"robots[{i}]", 3) for i, r in enumerate(robots)]
    workspace, discs = workspace_and_obstacles(data)
    team = MultiRobotWorld(workspace, discs, radii)
    starts = team.check_configuration(starts, "start")
    goals = team.check_configuration(goals, "goal")
    world = team.worlds[0] if len(radii) == 1 else team
    return world, tuple(Robot(r, s, g) for r, s, g in zip(team.radii, starts, goals, strict=True))


def _stand_in_k(scen: Scenario) -> float:
    """The k the load-time validation builds with (the check picks ``"auto"``'s at run time)."""
    return 4.0 if scen.navigation.k == AUTO else float(scen.navigation.k)


def _check_tables(data: object, extensions: tuple[str, ...] | None) -> None:
    """A table of tables, each known to this half or named in ``extensions`` (None: any)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"a scenario must be a table of tables, got {type(data).__name__}")
    if extensions is None:
        return
    known = set(TABLES) | set(extensions)
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise ScenarioError(f"unknown table [{unknown[0]}] (known: {', '.join(sorted(known))})")


def _settings(data: dict[str, Any]) -> dict[str, Any]:
    """The four settings tables, as keyword arguments of a scenario.

    ``[navigation] defaults = "paper"`` fills :data:`PAPER_DEFAULTS` where the file is silent.
    """
    nav_tab = table(data, "navigation", False)
    ctl_tab = table(data, "controller", False)
    chosen = nav_tab.get("defaults", "tool")
    if chosen not in DEFAULTS:
        raise ScenarioError(f"navigation.defaults must be one of {', '.join(DEFAULTS)}, got "
                            f"{short_repr(chosen)}")
    if chosen == "paper":
        nav_tab = {**PAPER_DEFAULTS["navigation"], **nav_tab}
        ctl_tab = {**PAPER_DEFAULTS["controller"], **ctl_tab}
    return {
        "navigation": settings(NavigationSettings, nav_tab, "navigation"),
        "controller": settings(ControllerSettings, ctl_tab, "controller"),
        "simulation": settings(SimulationSettings, table(data, "simulation", False),
                               "simulation"),
        "error": settings(ErrorSettings, table(data, "error", False), "error"),
    }


def _check_settings(scen: Scenario, free_radius: float) -> None:
    """The ranges of the settings tables shared by one and several robots."""
    if scen.navigation.kind not in NAVIGATION_KINDS:
        raise ScenarioError(f"navigation.kind must be one of {', '.join(NAVIGATION_KINDS)}, got "
                            f"{scen.navigation.kind!r}")
    if scen.controller.argmax not in {m.value for m in Argmax}:
        raise ScenarioError(
            f"controller.argmax must be 'rate' or 'paper', got {scen.controller.argmax!r}"
        )
    if scen.controller.shaping not in {m.value for m in Shaping}:
        raise ScenarioError(
            f"controller.shaping must be 'none' or 'log', got {scen.controller.shaping!r}"
        )
    if scen.controller.saturation not in {m.value for m in Saturation}:
        raise ScenarioError(
            f"controller.saturation must be one of {', '.join(m.value for m in Saturation)}, "
            f"got {scen.controller.saturation!r}"
        )
    if scen.error.spread not in {m.value for m in Spread}:
        raise ScenarioError(f"error.spread must be 'std' or 'variance', got {scen.error.spread!r}")
    if not scen.controller.dt > 0:
        raise ScenarioError(f"controller.dt must be > 0 s, got {scen.controller.dt}")
    if not scen.simulation.t_end > 0:
        raise ScenarioError(f"simulation.t_end must be > 0 s, got {scen.simulation.t_end}")
    hl = scen.navigation.heading_length
    if hl is not None and not hl <= MAX_HEADING_LENGTH * free_radius:
        raise ScenarioError(
            f"navigation.heading_length = {hl:g} m is longer than {MAX_HEADING_LENGTH:g} x the "
            f"free workspace radius ({free_radius:g} m); give a length near the robot's")
    periods = step_count(scen.controller.dt, scen.simulation.t_end, dt_name="controller.dt",
                         t_end_name="simulation.t_end")
    if periods < 1:
        raise ScenarioError(f"simulation.t_end = {scen.simulation.t_end:g} s is shorter than one "
                            f"control period, controller.dt = {scen.controller.dt:g} s")
    if scen.navigation.kind != TRANSFORMATION:
        check_k_bound(scen.navigation.k, *_bound_terms(scen))


def _bound_terms(scen: Scenario) -> tuple[float, Any, Any, float]:
    """What k's bound depends on: rho, the heading lengths, u_max and the control period."""
    nav = scen.with_k(1.0)
    lengths = nav.heading_lengths if isinstance(nav, TeamNavigationFunction) else \
        [nav.heading_length]
    return scen.world.free_radius, lengths, scen.controller.u_max, scen.controller.dt


def k_bound(scen: Scenario) -> float:
    """The largest k this scenario's law can move with (:func:`controllers.navcheck.k_max`)."""
    return k_max(*_bound_terms(scen))


def load_scenario(path: str | Path, *, extensions: tuple[str, ...] | None = None) -> Scenario:
    """Read and validate a scenario TOML file (see :func:`scenario_from_dict`).

    Raises:
        ScenarioError: Missing or unreadable file, bad TOML, or an invalid world or setting.
    """
    return scenario_from_dict(read_toml(path), name=Path(path).stem, extensions=extensions)
