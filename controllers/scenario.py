"""Scenario files (TOML): the world, start and goal, and settings with defaults (see docs)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from controllers.directions import PHYSICS, HalfDirections, axes, half_directions
from controllers.errors import ScenarioError
from controllers.kinematic import step_count
from controllers.laws import Argmax, FavouredController, Saturation, Shaping, WholeSpaceController
from controllers.line_search import LineSearch
from controllers.multi import MultiNavigationFunction
from controllers.multi_laws import MultiFavouredController, MultiWholeSpaceController
from controllers.multi_world import MultiRobotWorld
from controllers.navcheck import (
    AUTO,
    NavigationCheck,
    check_k_bound,
    k_max,
    resolve_k,
    start_requests,
)
from controllers.navigation import NavigationFunction
from controllers.step_bound import StepBound
from controllers.transformation import TransformationNavigation
from controllers.velocity_error import PaperError, Spread
from controllers.world import MAX_OBSTACLES, Disc, SphereWorld

CONTROLLERS = ("favoured", "whole-space")
"""The laws a scenario can make (:meth:`Scenario.make_controller`)."""

MAX_HEADING_LENGTH = 10.0
"""``navigation.heading_length`` at most this many free workspace radii.

L_theta turns a heading error into a length (by default the robot's radius, the arc its rim
sweeps); at 10 radii a tenth of a radian of heading already weighs as much as the whole
workspace, and a far longer one overflows the navigation function's heading term.
"""


def k_setting(val: object, where: str) -> float | str:
    """``[navigation] k``: ``"auto"`` or a finite number >= 1.

    Its upper bound depends on the world and the law's step, so it is checked with the other
    settings (:func:`k_bound`, :func:`controllers.navcheck.check_k_bound`).
    """
    if val == AUTO:
        return AUTO
    if not _is_finite(val) or float(val) < 1:  # type: ignore[arg-type]
        raise ScenarioError(f"{where} must be \"auto\" or a finite number >= 1, got "
                            f"{_short(val)}")
    return float(val)  # type: ignore[arg-type]


TRANSFORMATION = "transformation"
NAVIGATION_KINDS = ("rimon-koditschek", TRANSFORMATION)
"""``[navigation] kind``: the paper's function (k checked or picked) or the navigation
transformation to a point world (:class:`~controllers.TransformationNavigation`, no k)."""
DEFAULTS = ("tool", "paper")
"""``[navigation] defaults``: this tool's (k = "auto", shaping "log") or the paper's (k = 4,
shaping "none"); keys given in the file override either."""
PAPER_DEFAULTS = {"navigation": {"k": 4.0},
                  "controller": {"shaping": "none", "line_search": False}}
"""What ``defaults = "paper"`` sets where the file does not: the paper's k and its law on phi,
sampled as written (no line search)."""


@dataclass(frozen=True)
class NavigationSettings:
    """``[navigation]``: the function, its exponent and heading length, and the defaults.

    Attributes:
        kind: One of :data:`NAVIGATION_KINDS`.
        k: Exponent >= 1, or ``"auto"``: the smallest k that passes the check
            (:mod:`controllers.navcheck`); a given k that fails is refused before the run.
        heading_length: L_theta (m); None: the robot radius.
        defaults: One of :data:`DEFAULTS`.
    """

    k: float | str = field(default=AUTO, metadata={"parse": k_setting})
    heading_length: float | None = None
    kind: str = "rimon-koditschek"
    defaults: str = "tool"


@dataclass(frozen=True)
class ControllerSettings:
    """``[controller]``: limits (m/s, m/s, rad/s), a (1/m), argmax, shaping, control period (s).

    ``directions``: the favoured law's half-directions, ``"axes"`` (eq. (5)), ``"physics"``
    (the set shipped with the physics map, given by the caller) or a tuple of 3-vectors of the
    scaled body velocity space (:class:`~controllers.HalfDirections`). ``saturation``: how both
    laws saturate, ``"own"`` (each its own, the paper's), ``"rational"`` or ``"clip"``
    (:class:`~controllers.Saturation`). ``line_search``: shorten a held command whose step
    would not lower V (:mod:`controllers.line_search`; the paper's defaults turn it off).
    """

    u_max: tuple[float, float, float] = (1e-2, 1e-2, 0.5)
    a: float = 1.0
    argmax: str = "rate"
    shaping: str = "log"
    dt: float = 0.01
    directions: str | tuple[tuple[float, float, float], ...] = field(
        default="axes", metadata={"parse": lambda val, where: directions_setting(val, where)})
    saturation: str = "own"
    line_search: bool = True


@dataclass(frozen=True)
class SimulationSettings:
    """``[simulation]``: duration (s) and seed of the error draws."""

    t_end: float = 30.0
    seed: int = 0


@dataclass(frozen=True)
class ErrorSettings:
    """``[error]``: the Section IV error model (see :class:`~controllers.PaperError`)."""

    c_fav: float = 0.1
    c_mix: float = 0.6
    floor: float = 0.0
    spread: str = "std"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        world: The sphere world.
        start: Start pose ``(3,)`` (m, m, rad).
        goal: Goal pose ``(3,)`` (m, m, rad).
        navigation: Navigation settings.
        controller: Controller settings.
        simulation: Simulation settings.
        error: Error-model settings.
        name: A label (the file stem).
    """

    world: SphereWorld
    start: np.ndarray
    goal: np.ndarray
    navigation: NavigationSettings = field(default_factory=NavigationSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    error: ErrorSettings = field(default_factory=ErrorSettings)
    name: str = "scenario"

    def navigation_function(self) -> NavigationFunction:
        """The navigation function for this world and goal.

        With a given k, that k (unchecked: :meth:`checked_navigation` checks it); with
        ``k = "auto"``, the k the check picks.
        """
        if self.navigation.kind == TRANSFORMATION:
            return self.transformation()
        if self.navigation.k == AUTO:
            return self.checked_navigation()[0]
        return self.with_k(float(self.navigation.k))

    def transformation(self) -> TransformationNavigation:
        """The k-free function of this world and goal (``kind = "transformation"``)."""
        return TransformationNavigation(self.world, self.goal, self.navigation.heading_length)

    def with_k(self, k: float) -> NavigationFunction:
        """The Rimon-Koditschek function of this world and goal with exponent ``k``."""
        return NavigationFunction(self.world, self.goal, k, self.navigation.heading_length)

    def checked_navigation(self) -> tuple[NavigationFunction, NavigationCheck]:
        """The function a run uses and its verdict, checked once per scenario object.

        Raises:
            ScenarioError: A given k leaves a spurious minimum (one line naming the smallest
                k that passes); see :func:`controllers.navcheck.resolve_k`.
        """
        return _checked(self, self.start, lambda nav: {
            kind: (lambda kind=kind: self.make_controller(kind, nav, physics_directions=axes()))
            for kind in CONTROLLERS})

    def make_controller(
        self, kind: str, nav: NavigationFunction | TransformationNavigation | None = None, *,
        physics_directions: HalfDirections | None = None,
    ) -> FavouredController | WholeSpaceController:
        """The law ``"favoured"`` or ``"whole-space"`` with the configured limits.

        ``physics_directions`` is the set ``directions = "physics"`` names (the physics layer's
        shipped favoured set); without it that keyword is refused.
        """
        nav = nav or self.navigation_function()
        c = self.controller
        # The transformation's barrier is thinner than a step: its sampled law is bounded by
        # the clearance (controllers.step_bound); the Rimon-Koditschek law is the paper's.
        bound = StepBound(self.world, c.dt, self.error_model()) \
            if isinstance(nav, TransformationNavigation) else None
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

    def error_model(self) -> PaperError:
        """The Section IV error model with the configured constants."""
        e = self.error
        return PaperError(
            np.asarray(self.controller.u_max), e.c_fav, e.c_mix, e.floor, Spread(e.spread)
        )


@dataclass(frozen=True)
class MultiScenario:
    """A validated scenario of several robots (``[[robots]]``), one central controller.

    The settings tables are those of :class:`Scenario` and apply to every robot (one ``u_max``,
    ``a``, shaping and control period for the team, one error model).

    Attributes:
        world: The world shared by the robots (its radii are the robots').
        starts: Start poses ``(N, 3)`` (m, m, rad), a free configuration.
        goals: Goal poses ``(N, 3)`` (m, m, rad), a free configuration.
        navigation: Navigation settings (k and heading length for every robot).
        controller: Controller settings.
        simulation: Simulation settings.
        error: Error-model settings.
        name: A label (the file stem).
    """

    world: MultiRobotWorld
    starts: np.ndarray
    goals: np.ndarray
    navigation: NavigationSettings = field(default_factory=NavigationSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    error: ErrorSettings = field(default_factory=ErrorSettings)
    name: str = "scenario"

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return self.world.n_robots

    def navigation_function(self) -> MultiNavigationFunction:
        """The multi-robot navigation function for these goals (as :class:`Scenario`'s)."""
        if self.navigation.k == AUTO:
            return self.checked_navigation()[0]
        return self.with_k(float(self.navigation.k))

    def with_k(self, k: float) -> MultiNavigationFunction:
        """The multi-robot function for these goals with exponent ``k``."""
        return MultiNavigationFunction(self.world, self.goals, k, self.navigation.heading_length)

    def checked_navigation(self) -> tuple[MultiNavigationFunction, NavigationCheck]:
        """The function a run uses and its verdict (``check_k_multi`` with the run's start)."""
        return _checked(self, self.starts, lambda nav: {
            kind: (lambda kind=kind: self.make_multi_controller(kind, nav))
            for kind in CONTROLLERS})

    def make_multi_controller(
        self, kind: str, nav: MultiNavigationFunction | None = None
    ) -> MultiFavouredController | MultiWholeSpaceController:
        """The central law ``"favoured"`` or ``"whole-space"`` with the configured limits.

        Raises:
            ScenarioError: ``kind`` is not one of :data:`CONTROLLERS`.
        """
        nav = nav or self.navigation_function()
        c = self.controller
        search = LineSearch(c.dt) if c.line_search else None
        if kind == "favoured":
            return MultiFavouredController(nav, np.asarray(c.u_max), c.a, Argmax(c.argmax),
                                           Shaping(c.shaping), line_search=search)
        if kind == "whole-space":
            return MultiWholeSpaceController(nav, np.asarray(c.u_max), c.a, Shaping(c.shaping),
                                             line_search=search)
        raise ScenarioError(f"controller must be one of {', '.join(CONTROLLERS)}, got {kind!r}")

    def error_model(self) -> PaperError:
        """The Section IV error model with the configured constants (the same for each robot)."""
        e = self.error
        return PaperError(
            np.asarray(self.controller.u_max), e.c_fav, e.c_mix, e.floor, Spread(e.spread)
        )


def _checked(scen: Scenario | MultiScenario, start: np.ndarray,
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

``[robot]`` makes a :class:`Scenario`, ``[[robots]]`` (one table per robot) a
:class:`MultiScenario`; a file gives one of the two (:func:`is_multi`)."""

ROBOT_KEYS = ("radius", "start", "goal")
"""The keys of ``[robot]`` and of each ``[[robots]]`` table this half reads."""


def table(data: dict[str, Any], key: str, required: bool) -> dict[str, Any]:
    """The table ``[key]`` of parsed TOML ({} when absent and not required)."""
    val = data.get(key)
    if val is None:
        if required:
            raise ScenarioError(f"missing [{key}] table")
        return {}
    if not isinstance(val, dict):
        raise ScenarioError(f"[{key}] must be a table")
    return val


def only_keys(tab: dict[str, Any], known: tuple[str, ...], where: str) -> dict[str, Any]:
    """``tab`` itself, after refusing any key not in ``known`` (a ScenarioError naming it)."""
    unknown = sorted(str(k) for k in set(tab) - set(known))
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]} (known: {', '.join(known)})")
    return tab


def number(tab: dict[str, Any], key: str, where: str) -> float:
    """``tab[key]`` as a finite float (not a bool), else a ScenarioError naming ``where.key``."""
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if not _is_finite(val):
        raise ScenarioError(f"{where}.{key} must be a finite number, got {_short(val)}")
    return float(val)


def _is_finite(val: object) -> bool:
    """A finite int or float (not a bool); an int too large for a float is not."""
    if isinstance(val, bool) or not isinstance(val, int | float):
        return False
    try:
        return math.isfinite(float(val))
    except OverflowError:
        return False


def _short(val: object) -> str:
    """``repr(val)``, cut to 80 characters for a one-line message."""
    text = repr(val)
    return text if len(text) <= 80 else text[:77] + "..."


def vector(tab: dict[str, Any], key: str, where: str, n: int) -> tuple[float, ...]:
    """``tab[key]`` as ``n`` finite floats, else a ScenarioError naming ``where.key``."""
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if (
        not isinstance(val, list)
        or len(val) != n
        or not all(_is_finite(v) for v in val)
    ):
        raise ScenarioError(f"{where}.{key} must be {n} finite numbers, got {_short(val)}")
    return tuple(float(v) for v in val)


def directions_setting(val: object, where: str) -> str | tuple[tuple[float, ...], ...]:
    """``[controller] directions``: "axes", "physics", or a positively spanning list of 3-vectors.

    Returns the word, or the unit vectors as a tuple of 3-tuples.

    Raises:
        ScenarioError: One line naming ``where`` (see :func:`~controllers.half_directions`).
    """
    if val == PHYSICS:
        return PHYSICS  # resolved, or refused, by Scenario.make_controller
    dirs = half_directions(val, where)
    return "axes" if dirs.is_axes else tuple(tuple(v) for v in dirs.vectors.tolist())


def settings(cls: type, tab: dict[str, Any], where: str) -> Any:
    """A settings dataclass from a table: unknown keys refused, types from the field defaults.

    Tuple defaults take that many finite numbers, strings a string, booleans true or false,
    integers an integer >= 1 (>= 0 for ``seed``), floats a finite number; ranges are the
    caller's to check. A field with a ``"parse"`` entry in its metadata is read by that
    function ``(value, "where.key")``.
    """
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(tab) - set(names))
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]} (known: {', '.join(names)})")
    kwargs: dict[str, Any] = {}
    for key, val in tab.items():
        default = names[key].default
        parse = names[key].metadata.get("parse")
        if parse is not None:
            kwargs[key] = parse(val, f"{where}.{key}")
        elif isinstance(default, tuple):
            kwargs[key] = vector(tab, key, where, len(default))
        elif isinstance(default, str):
            if not isinstance(val, str):
                raise ScenarioError(f"{where}.{key} must be a string, got {_short(val)}")
            kwargs[key] = val
        elif isinstance(default, bool):
            if not isinstance(val, bool):
                raise ScenarioError(f"{where}.{key} must be true or false, got {_short(val)}")
            kwargs[key] = val
        elif isinstance(default, int):
            low = 0 if key == "seed" else 1
            if isinstance(val, bool) or not isinstance(val, int) or val < low:
                raise ScenarioError(f"{where}.{key} must be an integer >= {low}, got "
                                    f"{_short(val)}")
            kwargs[key] = val
        else:
            kwargs[key] = number(tab, key, where)
    return cls(**kwargs)


def scenario_from_dict(data: dict[str, Any], *, name: str = "scenario",
                       extensions: tuple[str, ...] | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML.

    Args:
        data: The parsed TOML.
        name: A label.
        extensions: Further tables a caller reads and validates itself (e.g. ``stickslip_mj``'s
            ``[physics]``, ``[camera]``, ``[estimator]``): skipped here, and every other unknown
            table refused. None (the default, this package alone): every table it does not
            read is passed over (:data:`TABLES`).

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    _check_tables(data, extensions)
    if "robots" in data:
        robots = data["robots"]
        if not (isinstance(robots, list) and robots and all(isinstance(r, dict) for r in robots)):
            raise ScenarioError(f"robots = {str(robots)[:40]} is not an array of [[robots]] "
                                f"tables; here give one [robot] table")
        raise ScenarioError("this scenario has several robots ([[robots]]); here give one "
                            "[robot] (stickslip navigate runs several)")
    table(data, "workspace", True)  # a missing [workspace] is named before [robot]
    robot = only_keys(table(data, "robot", True), ROBOT_KEYS, "robot")
    workspace, discs = _workspace_and_obstacles(data)
    world = SphereWorld(workspace, discs, number(robot, "radius", "robot"))
    start = world.check_pose(vector(robot, "start", "robot", 3), "robot.start")
    goal = world.check_pose(vector(robot, "goal", "robot", 3), "robot.goal")
    scen = Scenario(
        world=world,
        start=start,
        goal=goal,
        **_settings(data),
        name=name,
    )
    _check_settings(scen, world.free_radius)
    # Build the objects once so every setting is checked here, at the boundary. The physics'
    # favoured set is not known here (stickslip_mj resolves and checks it); the axes stand in.
    nav = scen.transformation() if scen.navigation.kind == TRANSFORMATION else \
        scen.with_k(_stand_in_k(scen))
    stand_in = axes() if scen.controller.directions == PHYSICS else None
    for kind in CONTROLLERS:
        scen.make_controller(kind, nav, physics_directions=stand_in)
    scen.error_model()
    return scen


def is_multi(data: dict[str, Any]) -> bool:
    """True if parsed TOML describes several robots (a ``[[robots]]`` array of tables)."""
    return isinstance(data, dict) and "robots" in data


def multi_scenario_from_dict(data: dict[str, Any], *, name: str = "scenario",
                             extensions: tuple[str, ...] | None = None,
                             robot_keys: tuple[str, ...] | None = None) -> MultiScenario:
    """Build and validate a :class:`MultiScenario` from parsed TOML with ``[[robots]]``.

    Each ``[[robots]]`` table gives ``radius`` (m), ``start`` and ``goal`` ``[x, y, theta]``
    (m, m, rad); the world and the poses are validated by
    :class:`~controllers.MultiRobotWorld` (overlapping or coincident starts or goals, a pose
    that is not free, robots that cannot fit).

    Args:
        data: The parsed TOML.
        name: A label.
        extensions: Further tables a caller reads and validates itself (see
            :func:`scenario_from_dict`).
        robot_keys: Further keys of each ``[[robots]]`` table a caller reads itself (e.g. the
            physics' ``preset`` and ``seed``): skipped here, every other key refused. None (the
            default, alone): the keys it does not read are passed over.

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    _check_tables(data, extensions)
    if "robot" in data:
        raise ScenarioError("give either [robot] (one robot) or [[robots]] (several), not both")
    table(data, "workspace", True)
    robots = data["robots"]
    if not isinstance(robots, list) or not all(isinstance(r, dict) for r in robots):
        raise ScenarioError("robots must be an array of tables [[robots]]")
    if not robots:
        raise ScenarioError("robots: at least one [[robots]] table is needed, got none")
    if len(robots) > MAX_ROBOTS:
        raise ScenarioError(f"{len(robots)} robots are more than the {MAX_ROBOTS} a scenario "
                            f"may have")
    if robot_keys is not None:
        for i, r in enumerate(robots):
            only_keys(r, ROBOT_KEYS + tuple(robot_keys), f"robots[{i}]")
    radii = tuple(number(r, "radius", f"robots[{i}]") for i, r in enumerate(robots))
    starts = [vector(r, "start", f"robots[{i}]", 3) for i, r in enumerate(robots)]
    goals = [vector(r, "goal", f"robots[{i}]", 3) for i, r in enumerate(robots)]
    workspace, discs = _workspace_and_obstacles(data)
    world = MultiRobotWorld(workspace, discs, radii)
    scen = MultiScenario(
        world=world,
        starts=world.check_configuration(starts, "start"),
        goals=world.check_configuration(goals, "goal"),
        **_settings(data),
        name=name,
    )
    _check_settings(scen, world.free_radius)
    if scen.navigation.kind == TRANSFORMATION:
        raise ScenarioError("navigation.kind = \"transformation\" is for one robot: this "
                            "package has no navigation transformation of the 2N-dimensional "
                            "team configuration space; give kind = \"rimon-koditschek\"")
    if scen.controller.directions != "axes":
        raise ScenarioError("controller.directions must be \"axes\" with several robots (the "
                            "central law moves each robot along its body axes, eq. (5))")
    if scen.controller.saturation != "own":
        raise ScenarioError("controller.saturation must be \"own\" with several robots (the "
                            "central laws saturate as the paper's)")
    # Build the objects once so every setting is checked here, at the boundary.
    nav = scen.with_k(_stand_in_k(scen))
    for kind in CONTROLLERS:
        scen.make_multi_controller(kind, nav)
    scen.error_model()
    return scen


def _stand_in_k(scen: Scenario | MultiScenario) -> float:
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


def _workspace_and_obstacles(data: dict[str, Any]) -> tuple[Disc, tuple[Disc, ...]]:
    """``[workspace]`` and ``[[obstacles]]`` as discs (validated as a world by the caller)."""
    ws = only_keys(table(data, "workspace", True), ("center", "radius"), "workspace")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list) or not all(isinstance(o, dict) for o in obstacles):
        raise ScenarioError("obstacles must be an array of tables [[obstacles]]")
    if len(obstacles) > MAX_OBSTACLES:
        raise ScenarioError(f"{len(obstacles)} obstacles are more than the {MAX_OBSTACLES} a "
                            f"world may have")
    for i, o in enumerate(obstacles):
        only_keys(o, ("center", "radius"), f"obstacles[{i}]")
    discs = tuple(
        Disc(vector(o, "center", f"obstacles[{i}]", 2), number(o, "radius", f"obstacles[{i}]"))
        for i, o in enumerate(obstacles)
    )
    return Disc(vector(ws, "center", "workspace", 2), number(ws, "radius", "workspace")), discs


def _settings(data: dict[str, Any]) -> dict[str, Any]:
    """The four settings tables, as keyword arguments of a scenario.

    ``[navigation] defaults = "paper"`` fills :data:`PAPER_DEFAULTS` where the file is silent.
    """
    nav_tab = table(data, "navigation", False)
    ctl_tab = table(data, "controller", False)
    chosen = nav_tab.get("defaults", "tool")
    if chosen not in DEFAULTS:
        raise ScenarioError(f"navigation.defaults must be one of {', '.join(DEFAULTS)}, got "
                            f"{_short(chosen)}")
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


def _check_settings(scen: Scenario | MultiScenario, free_radius: float) -> None:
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


def _bound_terms(scen: Scenario | MultiScenario) -> tuple[float, Any, Any, float]:
    """What k's bound depends on: rho, the heading lengths, u_max and the control period."""
    nav = scen.with_k(1.0)
    lengths = nav.heading_lengths if isinstance(nav, MultiNavigationFunction) else \
        [nav.heading_length]
    return scen.world.free_radius, lengths, scen.controller.u_max, scen.controller.dt


def k_bound(scen: Scenario | MultiScenario) -> float:
    """The largest k this scenario's law can move with (:func:`controllers.navcheck.k_max`)."""
    return k_max(*_bound_terms(scen))


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a scenario TOML file.

    Raises:
        ScenarioError: Missing or unreadable file, not UTF-8, or bad TOML.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8-sig")  # a byte-order mark (some editors) is dropped
    except IsADirectoryError:
        raise ScenarioError(f"scenario {str(p)!r} is a folder; give a scenario TOML file or a "
                            f"shipped scenario's name") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {str(p)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario {str(p)!r} is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an integer too long
        raise ScenarioError(f"scenario {str(p)!r} is not valid TOML: {exc}") from None
    return data


def load_scenario(path: str | Path, *, extensions: tuple[str, ...] | None = None) -> Scenario:
    """Read and validate a scenario TOML file (see :func:`scenario_from_dict`).

    Raises:
        ScenarioError: Missing or unreadable file, bad TOML, or an invalid world or setting.
    """
    return scenario_from_dict(read_toml(path), name=Path(path).stem, extensions=extensions)


def load_multi_scenario(path: str | Path, *,
                        extensions: tuple[str, ...] | None = None) -> MultiScenario:
    """Read and validate a scenario TOML file of several robots (:func:`multi_scenario_from_dict`).

    Raises:
        ScenarioError: Missing or unreadable file, bad TOML, no ``[[robots]]``, or an invalid
            world, pose or setting.
    """
    data = read_toml(path)
    if not is_multi(data):
        raise ScenarioError(f"scenario {str(path)!r} has no [[robots]] tables; it is a "
                            f"one-robot scenario")
    return multi_scenario_from_dict(data, name=Path(path).stem, extensions=extensions)
