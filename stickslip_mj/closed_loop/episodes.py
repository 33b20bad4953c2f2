"""Scenario episodes on the physics model, from a scenario file to written results.

Builds the scene, the drive maps, the controllers and the feedback, runs the closed loop and
writes the results.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers import CONTROLLERS, Controller, ScenarioError, SphereWorld, a_for_period
from controllers.directions import PHYSICS
from stickslip_mj.closed_loop.logs import CONTROL_LOG, write_control_log
from stickslip_mj.closed_loop.loop import LoopSettings, Sensing, run_closed_loop
from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.closed_loop.scenario import (
    LEARNED,
    PhysicsScenario,
    PhysicsSettings,
)
from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.constraint import Constraint
from stickslip_mj.maps.drive_map import DriveMap
from stickslip_mj.maps.errormap_result import shipped_constraint
from stickslip_mj.maps.whole_space import shipped_favoured_set
from stickslip_mj.physics.hardware import GRAVITY
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.params import Preset
from stickslip_mj.physics.world_scene import build_navigation_model

# The favoured law keeps its axis until another is this much better (controllers.laws): on the
# physics an axis change costs a start-up transient, and with h = 1 the law chatters between x
# and y every period where their gradient components are alike. (4) tightens to sum c < 1/h.
PHYSICS_HYSTERESIS = 1.5
# Near the goal both laws are linear with decay rate lambda = u_max H / a; held over a control
# period T the error is multiplied by (1 - lambda T) per period. With the calibrated u_max
# (28 mm/s) and the scenario's a = 1 /m, lambda T reached 1.5 on paper_sim and the robots locked
# into a period-2 oscillation of +-0.16 um about the goal (the drive's gain error of ~30% in
# scanning pushed it over 2). `a` is raised, for both laws alike, until lambda T <= this.
GOAL_DECAY_PER_PERIOD = 0.5


@dataclass(frozen=True)
class PhysicsSetup:
    """Everything a physics episode of a scenario is built from.

    Attributes:
        preset: robot preset name.
        u_max: favoured-direction limits, (3,), m/s, m/s, rad/s, and where they come from.
        u_max_source: "calibration" (constraint (3)-(4) of the shipped map) or "scenario".
        settings: loop timing.
    """

    preset: str | Preset
    u_max: np.ndarray
    u_max_source: str
    settings: LoopSettings


def physics_u_max(preset: str, scenario: PhysicsScenario, constraint: Constraint | None = None,
                  *, built: BuiltModel | None = None) -> tuple[np.ndarray, str]:
    """u_max of the favoured law from the calibration's constraint (3)-(4).

    The constraint is ``constraint`` if given, else the shipped error map's of ``preset``
    (checked against ``built`` if given, else against a fresh build of the preset).
    Falls back to the scenario's [controller] u_max where no constraint holds on every axis.
    """
    cons = shipped_constraint(preset, built=built) if constraint is None else constraint
    if cons is None or not np.all(cons.ok):
        return np.asarray(scenario.controller.u_max, float), "scenario"
    return np.asarray(cons.u_max, float), "calibration"


def setup_for(scenario: PhysicsScenario, *, preset: str | Preset | None = None,
              t_end: float | None = None, constraint: Constraint | None = None,
              built: BuiltModel | None = None) -> PhysicsSetup:
    """The physics setup of a scenario (its [physics] table; defaults where it has none).

    A :class:`Preset` (a build of its own) needs its own ``constraint``; a preset name uses its
    shipped error map's unless one is given, checked against ``built`` (the model in use, if
    built already).
    """
    phys = scenario.physics
    preset = preset or phys.preset
    u_max, source = capped(*physics_u_max(preset, scenario, constraint, built=built), phys)
    return PhysicsSetup(preset, u_max, source, loop_settings(phys, t_end))


def capped(u_max: np.ndarray, source: str, phys: PhysicsSettings) -> tuple[np.ndarray, str]:
    """u_max capped by ``[physics] u_max_cap`` (where it caps), and its source said so."""
    if np.any(np.isfinite(phys.u_max_cap)):
        return (np.minimum(u_max, np.asarray(phys.u_max_cap, float)),
                source + " capped by [physics] u_max_cap")
    return u_max, source


def loop_settings(phys: PhysicsSettings, t_end: float | None = None) -> LoopSettings:
    """The loop timing of a ``[physics]`` table (``t_end`` overrides its t_end)."""
    return LoopSettings(control_period=phys.control_period,
                        t_end=phys.t_end if t_end is None else t_end,
                        record_every=phys.record_every)


def checked_navigation(scenario: PhysicsScenario) -> Any:
    """The scenario's checked navigation function (:meth:`controllers.Scenario.checked_navigation`).

    Raises:
        UserError: A k with spurious minima, one line naming the smallest k that passes.
    """
    try:
        return scenario.checked_navigation()[0]
    except ScenarioError as exc:
        raise UserError(str(exc)) from None


def make_controllers(scenario: PhysicsScenario, kinds: Sequence[str], u_max: np.ndarray,
                     control_period: float = LoopSettings().control_period, *,
                     built: BuiltModel | None = None) -> list[Controller]:
    """The scenario's controllers set up for the physics.

    With the physics u_max, an ``a`` that keeps the sampled loop monotone at the goal
    (GOAL_DECAY_PER_PERIOD), and the favoured law's hysteresis. ``directions = "physics"`` is
    the favoured set of ``built``'s shipped whole-space map (maps.whole_space).
    """
    nav = checked_navigation(scenario)
    u_max = np.asarray(u_max, float)
    a = max(scenario.controller.a,
            a_for_period(nav, u_max, control_period, target=GOAL_DECAY_PER_PERIOD))
    physics_set = None
    if scenario.controller.directions == PHYSICS and "favoured" in kinds:
        if built is None:
            raise UserError("directions = 'physics' needs the model its favoured set is of")
        physics_set = shipped_favoured_set(built).half_directions()
    out = []
    for kind in kinds:
        c = scenario.make_controller(kind, nav, physics_directions=physics_set)
        c = dataclasses.replace(c, u_max=u_max, a=a)
        if c.step_bound is not None:  # the transformation kind: bounded per control period
            c = dataclasses.replace(c, step_bound=dataclasses.replace(c.step_bound,
                                                                      dt=control_period))
        if c.line_search is not None:  # its steps are held for the loop's control period
            c = dataclasses.replace(c, line_search=dataclasses.replace(c.line_search,
                                                                        dt=control_period))
        if kind == "favoured":
            c = dataclasses.replace(c, hysteresis=max(PHYSICS_HYSTERESIS,
                                                      getattr(c, "hysteresis", 1.0)))
        out.append(c)
    return out


def make_sensing(scenario: PhysicsScenario, built: BuiltModel, seed: int) -> Sensing:
    """Camera and filter from the scenario's [camera] / [estimator] tables (none if absent)."""
    if scenario.camera.kind == "none":
        return Sensing()
    from stickslip_mj.closed_loop.camera import make_camera

    camera = make_camera(dataclasses.replace(scenario.camera, seed=seed), built, scenario.world)
    return sensing_with(scenario, built, camera)


def sensing_with(scenario: PhysicsScenario, built: BuiltModel, camera) -> Sensing:
    """The pose feedback of one robot with a given camera, and the scenario's filter around it.

    The filter is the [estimator] table's (none: the camera's latest frame is used); without a
    camera the robot's true pose is.

    Args:
        scenario: its [estimator] and [physics] stop distance.
        built: the robot's model (its friction and sizes bound the filter's prediction).
        camera: a camera (closed_loop.camera), or None.
    """
    if camera is None:
        return Sensing()
    from stickslip_mj.closed_loop.estimation import FrictionLimitedPrediction, make_estimator

    est_cfg = scenario.estimator
    estimator = None
    stop = scenario.physics.stop_distance
    if est_cfg.kind != "none":
        estimator = make_estimator(est_cfg, camera)  # starts from the first frame
        robot = built.preset.robot
        # Where the robot turns about is not known to the filter: any point under the platform.
        estimator.rotation_lever = robot.platform_radius
        estimator = FrictionLimitedPrediction(estimator, robot.friction * GRAVITY,
                                              robot.leg_radius)
        stop = est_cfg.stop_distance
    return Sensing(camera=camera, estimator=estimator, stop_distance=stop)


def drive_map(kind: str | None, scenario: PhysicsScenario, built: BuiltModel,
              inverse: InverseMap) -> DriveMap:
    """What turns a law's requests into axis commands on the physics: a DriveMap.

    The favoured law (``kind``) on the physics' own set (``directions = "physics"``) drives with
    the strategy its set was measured with; any other law (or ``kind`` None: a policy's
    requests) with ``[physics] drive``: ``superpose`` (the
    inverse map itself), ``budget`` or ``vector`` (maps.strategies), or ``learned`` (the
    whole-space map, maps.whole_space.WholeSpaceMap).
    """
    from stickslip_mj.maps.strategies import planner
    from stickslip_mj.maps.whole_space import WholeSpaceData, WholeSpaceMap

    robot = built.preset.robot
    if kind == "favoured" and scenario.controller.directions == PHYSICS:
        return planner(inverse, robot, WholeSpaceData.for_model(built).drive)
    drive = scenario.physics.drive
    if drive == "superpose":
        return inverse
    if drive == LEARNED:
        return WholeSpaceMap(WholeSpaceData.for_model(built), inverse, built)
    return planner(inverse, robot, drive)


@dataclass(frozen=True)
class PhysicsParts:
    """What every physics episode of a scenario runs on.

    Attributes:
        built: the navigation scene, compiled once.
        setup: u_max and the loop timing (:func:`setup_for`).
        inverse: the inverse drive map.
    """

    built: BuiltModel
    setup: PhysicsSetup
    inverse: InverseMap


def physics_parts(scenario: PhysicsScenario, *, preset: str | Preset | None = None,
                  t_end: float | None = None, obstacle_kind: str = "disc",
                  inverse: InverseMap | None = None, constraint: Constraint | None = None
                  ) -> PhysicsParts:
    """Build the scene of a scenario, its setup and its inverse map (see :func:`run_physics`).

    Args:
        scenario: the scenario.
        preset: robot preset (default the scenario's [physics] preset).
        t_end: simulated time, s (default the scenario's).
        obstacle_kind: how obstacles are built (stickslip_mj.physics.world_scene).
        inverse: the inverse map (default the preset's shipped one, checked against the model).
        constraint: constraint (3)-(4) giving u_max (default the shipped error map's).

    Returns:
        The parts.
    """
    # The model is compiled once: the navigation scene also stands for the robot in the maps'
    # provenance checks (it carries the preset, its numerics and the robot files' model_hash).
    built = build_navigation_model(preset or scenario.physics.preset, scenario.world,
                                   obstacle_kind=obstacle_kind)
    setup = setup_for(scenario, preset=preset, t_end=t_end, constraint=constraint, built=built)
    imap = inverse if inverse is not None else InverseMap.for_model(built)
    return PhysicsParts(built, setup, imap)


def run_physics(scenario: PhysicsScenario, kinds: Sequence[str] = CONTROLLERS, *,
                preset: str | Preset | None = None, t_end: float | None = None, seed: int = 0,
                obstacle_kind: str = "disc", nthread: int = 0,
                progress: Callable[[float], None] | None = None,
                inverse: InverseMap | None = None, constraint: Constraint | None = None
                ) -> list[Any]:
    """Run the scenario on the physics, one result per controller kind: the one runner.

    One robot: its own model, one robot per kind, in one batch (a ``LoopResult`` each). A
    :class:`Preset` of a build with no shipped maps (stickslip_mj.apps.study) comes with its own
    ``inverse`` map and ``constraint``; by default both are the shipped ones of the preset. A
    team (``scenario.is_team``): every robot in one scene under one central law, one run per
    kind (stickslip_mj.closed_loop.team, a ``TeamResult`` each); its robots' presets, maps and
    obstacles are their own, so ``preset``, ``obstacle_kind``, ``inverse`` and ``constraint``
    are one robot's. (The scene of a team of one is the one robot's model, bit for bit:
    tests/closed_loop/test_team.py.)

    Raises:
        UserError: An unknown kind, or one robot's option with a team.
    """
    for k in kinds:
        if k not in CONTROLLERS:
            raise UserError(f"unknown controller {k!r}; accepted: {', '.join(CONTROLLERS)}")
    if scenario.is_team:
        return _run_team(scenario, kinds, preset=preset, t_end=t_end, seed=seed,
                         obstacle_kind=obstacle_kind, nthread=nthread, progress=progress,
                         own_maps=inverse is not None or constraint is not None)
    parts = physics_parts(scenario, preset=preset, t_end=t_end, obstacle_kind=obstacle_kind,
                          inverse=inverse, constraint=constraint)
    built, setup, imap = parts.built, parts.setup, parts.inverse
    try:
        ctrls = make_controllers(scenario, kinds, setup.u_max, setup.settings.control_period,
                                 built=built)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    sensing = [make_sensing(scenario, built, seed) for _ in kinds]
    maps = [drive_map(k, scenario, built, imap) for k in kinds]
    results = run_closed_loop([built] * len(kinds), ctrls, maps,
                              world=scenario.world, start=scenario.start, goal=scenario.goal,
                              settings=setup.settings, labels=list(kinds), sensing=sensing,
                              nthread=nthread, progress=progress)
    world_meta = world_to_meta(scenario.world)
    out = []
    for r in results:
        tr = r.trajectory
        meta = dict(tr.meta, world=world_meta, goal=[float(v) for v in scenario.goal],
                    controller=r.label, scenario=scenario.name, u_max=setup.u_max.tolist(),
                    u_max_source=setup.u_max_source)
        out.append(dataclasses.replace(
            r, trajectory=dataclasses.replace(tr, meta=meta),
            extra=dict(u_max=setup.u_max.tolist(), u_max_source=setup.u_max_source,
                       preset=getattr(setup.preset, "name", setup.preset),
                       a=float(ctrls[0].a))))
    return out


def _run_team(scenario: PhysicsScenario, kinds: Sequence[str], *, preset: Any,
              t_end: float | None, seed: int, obstacle_kind: str, nthread: int,
              progress: Callable[[float], None] | None, own_maps: bool) -> list[Any]:
    """:func:`run_physics` for a team: stickslip_mj.closed_loop.team, one run per kind."""
    from stickslip_mj.closed_loop.team import run_team_physics
    from stickslip_mj.core.progress import stages

    if preset is not None or obstacle_kind != "disc" or own_maps:
        raise UserError("a preset, an obstacle kind or maps of their own are one robot's; a "
                        "team's robots take theirs from their [[robots]] tables")
    parts = stages(progress, [1.0] * len(kinds))
    return [run_team_physics(scenario, k, t_end=t_end, seed=seed, nthread=nthread,
                             progress=part) for k, part in zip(kinds, parts, strict=True)]


def world_to_meta(w: SphereWorld) -> dict:
    """A robot's world in the JSON form a trajectory's meta carries (read by the renderer)."""
    return {"workspace": {"center": [float(v) for v in w.workspace.center],
                          "radius": float(w.workspace.radius)},
            "obstacles": [{"center": [float(v) for v in o.center], "radius": float(o.radius)}
                          for o in w.obstacles],
            "robot_radius": float(w.robot_radius)}


LOG_FORMAT = CONTROL_LOG  # the control-rate log of one robot's physics run (closed_loop.logs)


def save_result(result: LoopResult, folder: pathlib.Path, stem: str) -> tuple[pathlib.Path,
                                                                               pathlib.Path]:
    """Write the physics trajectory (renderable) and the control-rate log, atomically."""
    traj = result.trajectory.save(folder / f"{stem}.npz")
    log = write_control_log(folder / f"{stem}_control.npz", dict(
        t=result.t, q=result.pose, used=result.used, measured=result.measured, u=result.u,
        direction=result.direction, distance=result.distance, clearance=result.clearance,
        goal=result.goal), result.summary())
    return traj, log
