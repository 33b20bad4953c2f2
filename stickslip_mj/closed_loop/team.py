"""Several robots in one MuJoCo scene under one central law: the physics of issue 11.

The robots stand on the one plate of one scene (physics.world_scene.build_team_model), each with
its own preset, its own inverse drive map and its own six channels. Every control period the
central controller (controllers.Controller, as MiCRoN's one central computer) is given
every robot's pose at once and returns every robot's body velocity; the one
:class:`~stickslip_mj.closed_loop.loop.ClosedLoop` turns them into waveforms and steps the whole
scene in C. A robot touching an obstacle, the wall or another robot is read from its bumper's
contact sensor.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from controllers import (
    CONTROLLERS,
    Controller,
    MultiRobotWorld,
    ScenarioError,
    a_for_period,
)
from stickslip_mj.closed_loop.camera import team_cameras
from stickslip_mj.closed_loop.episodes import (
    GOAL_DECAY_PER_PERIOD,
    PHYSICS_HYSTERESIS,
    capped,
    checked_navigation,
    drive_map,
    loop_settings,
    physics_u_max,
    sensing_with,
    world_to_meta,
)
from stickslip_mj.closed_loop.logs import write_team_log
from stickslip_mj.closed_loop.loop import (
    ClosedLoop,
    ControlInstant,
    LoopSettings,
    Sensing,
    run_to_end,
)
from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.closed_loop.scenario import PhysicsScenario
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.progress import stages
from stickslip_mj.maps.calibration import DEFAULT_GRID, InverseMap, calibrate
from stickslip_mj.maps.drive_map import DriveMap
from stickslip_mj.maps.errormap import DEFAULT_AXIS_POINTS, measure_constraint
from stickslip_mj.maps.measure import Timing
from stickslip_mj.physics.model import BuiltModel, build_model
from stickslip_mj.physics.params import Preset, get_preset, robot_preset
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.physics.world_scene import build_team_model


@dataclass(frozen=True)
class TeamResult:
    """One closed-loop episode of several robots in one scene.

    Satisfies the figures' view of a multi-robot run (``n_robots``, ``pose``, ``goals``,
    ``robot(i)``) as :class:`controllers.MultiKinematicResult` does.

    Attributes:
        label: the controller kind.
        robots: each robot's record (its own distance to its own goal, its clearance to the
            obstacles and the wall, its bumper's contacts with anything), in robot order.
        radii: the robot discs' radii, (N,), m.
        pairs: robot index pairs, (P, 2).
        pairwise_clearance: gap between the discs of each pair at the control instants,
            (m, P), m.
        extra: what the run was set up with (u_max per robot and its source, a, presets).
    """

    label: str
    robots: tuple[LoopResult, ...]
    radii: np.ndarray
    pairs: np.ndarray
    pairwise_clearance: np.ndarray
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return len(self.robots)

    @property
    def t(self) -> np.ndarray:
        """Control instants, (m,), s."""
        return self.robots[0].t

    @property
    def pose(self) -> np.ndarray:
        """True poses, (m, N, 3)."""
        return np.stack([r.pose for r in self.robots], axis=1)

    @property
    def goals(self) -> np.ndarray:
        """Goal poses, (N, 3)."""
        return np.stack([r.goal for r in self.robots])

    def robot(self, i: int) -> LoopResult:
        """Robot ``i``'s record (a :class:`controllers.NavigationResult`)."""
        return self.robots[i]

    @property
    def any_collided(self) -> bool:
        """Whether any bumper touched anything."""
        return any(r.collided for r in self.robots)

    @property
    def min_pairwise_clearance_m(self) -> float | None:
        """Closest approach of two robot discs over the run, m (None for one robot)."""
        return float(self.pairwise_clearance.min()) if self.pairwise_clearance.size else None

    def robot_min_clearance(self, i: int) -> float:
        """Robot ``i``'s closest approach to anything: obstacle, wall or another robot, m."""
        gaps = [self.robots[i].min_clearance_m]
        for p, (a, b) in enumerate(self.pairs):
            if i in (a, b):
                gaps.append(float(self.pairwise_clearance[:, p].min()))
        return min(gaps)

    def summary(self) -> dict:
        """The numbers the CLI prints (SI units), one object per robot under ``robots``."""
        robots = []
        for i, r in enumerate(self.robots):
            s = r.summary()
            s.pop("label")
            s["min_clearance_m"] = self.robot_min_clearance(i)
            robots.append(s)
        return dict(label=self.label, robots=robots,
                    min_pairwise_clearance_m=self.min_pairwise_clearance_m,
                    collided=self.any_collided, duration_s=float(self.t[-1]), **self.extra)


def run_team(built: BuiltModel, controller: Controller, imaps: Sequence[DriveMap], *,
             world: MultiRobotWorld, starts: np.ndarray, goals: np.ndarray,
             settings: LoopSettings | None = None, label: str = "team",
             sensing: Sequence[Sensing] | None = None, nthread: int = 0,
             progress: Callable[[float], None] | None = None,
             controls_out: list | None = None) -> TeamResult:
    """Run the robots of one scene to their goals under one central law.

    The law is given every robot's pose (as used: true, camera or estimate) each period and is
    held until it sees them all (a camera's first frames). A robot the stop rule has ended is
    held still while the others go on; the run ends at t_end or when every robot has stopped.

    Args:
        built: the team scene (physics.world_scene.build_team_model), N robots.
        controller: the central law, (1, N, 3) poses -> (1, N, 3) body velocities.
        imaps: each robot's drive map (its inverse map, or a strategy or learned map over it).
        world: the shared world (each robot's clearance in its own inflated world, and the
            robot pairs).
        starts: start poses, (N, 3).
        goals: goal poses, (N, 3).
        settings: timing (default LoopSettings()).
        label: the run's name.
        sensing: each robot's pose feedback (default: true poses).
        nthread: worker threads (0: all cores; one scene is one simulation).
        progress: called with the share done after each control period.
        controls_out: if a list, every period's channel voltages (1, nstep, nu) are appended
            to it (for benchmarks that replay them).

    Returns:
        The run.
    """
    n = len(built.robots)
    loop = ClosedLoop([built], imaps, world=list(world.worlds), goal=goals,
                      settings=settings or LoopSettings(), sensing=sensing, nthread=nthread)
    previous = np.full(n, -1)

    def policy(now: ControlInstant) -> tuple[np.ndarray, np.ndarray]:
        nonlocal previous
        if np.isnan(now.used[:, 0]).any():  # the law waits until it sees every robot
            return np.zeros((n, 3)), np.full(n, -2)
        u, j = controller.commands(now.used[None], previous[None])
        u, j = u[0], j[0].astype(int)
        previous = np.where(now.ready, j, previous)
        return u, j

    run_to_end(loop, loop.reset(np.asarray(starts, float)), policy, progress=progress,
               controls_out=controls_out)
    results = loop.results([f"robot{i}" for i in range(n)])
    pose = np.stack([r.pose for r in results], axis=1)
    return TeamResult(label=label, robots=tuple(results), radii=world.radius_array,
                      pairs=world.pairs, pairwise_clearance=world.pairwise_clearance(pose[..., :2]))


# Runs of the calibration (six half-directions at DEFAULT_GRID frequencies, and the zero drive
# of each axis) and of the constraint (3)-(4) (six half-directions at DEFAULT_AXIS_POINTS
# speeds), each of maps.measure.Timing().duration.
MAP_RUNS = (6 * DEFAULT_GRID + 6, 6 * DEFAULT_AXIS_POINTS)


def team_presets(scenario: PhysicsScenario) -> list[Preset]:
    """Each robot's preset: its table's preset, or the as-built robot of its build seed."""
    return [get_preset(r.preset) if r.seed is None else robot_preset(r.seed)
            for r in scenario.robot_physics]


def robot_maps(preset: Preset, view: BuiltModel, scenario: PhysicsScenario, *,
               nthread: int = 0, progress: Callable[[float], None] | None = None
               ) -> tuple[InverseMap, np.ndarray, str]:
    """One robot's inverse map and favoured-law u_max (with where it comes from).

    A shipped preset uses its shipped maps (checked against ``view``); another build (a build
    seed of its own) is calibrated and its constraint (3)-(4) measured first, on a model of that
    robot alone, at the shipped maps' settings (as ``stickslip study`` does).
    """
    if preset == get_preset(preset.name):
        u_max, source = physics_u_max(preset.name, scenario, built=view)
        return InverseMap.for_model(view), u_max, source
    alone = build_model(preset)
    parts = stages(progress, MAP_RUNS)
    imap = calibrate(alone, nthread=nthread, progress=parts[0])
    con = measure_constraint(alone, imap, nthread=nthread, progress=parts[1])
    u_max, source = physics_u_max(preset, scenario, con, built=alone)
    return imap, u_max, f"{source} (seed {preset.seed}, calibrated here)"


def run_team_physics(scenario: PhysicsScenario, kind: str = "favoured", *,
                     t_end: float | None = None, seed: int = 0, nthread: int = 0,
                     progress: Callable[[float], None] | None = None) -> TeamResult:
    """Run a ``[[robots]]`` scenario on the physics: one scene, one central law.

    Each robot drives with its own inverse map (:func:`robot_maps`: its preset's shipped one,
    or one calibrated here for a build seed of its own); its u_max is its constraint (3)-(4)
    (capped by ``[physics] u_max_cap``), and ``a`` is raised per robot until the sampled loop is
    monotone at its goal, as for one robot (closed_loop.episodes).

    Raises:
        UserError: an unknown kind, a robot disc smaller than its platform (the bumper), or a
            scene that cannot be built; EGLUnavailableError for a rendered camera without EGL.
    """
    if kind not in CONTROLLERS:
        raise UserError(f"unknown controller {kind!r}; accepted: {', '.join(CONTROLLERS)}")
    presets = team_presets(scenario)
    world = scenario.world
    for i, (r, p) in enumerate(zip(world.radii, presets, strict=True)):
        if r < p.robot.platform_radius:
            raise UserError(f"robots[{i}].radius = {r:g} m is smaller than the {p.name} "
                            f"platform's radius, {p.robot.platform_radius:g} m (its bumper): "
                            f"the navigation function would not keep the bumpers apart; give "
                            f"at least {p.robot.platform_radius:g} m for the physics")
    built = build_team_model(presets, world.worlds[0])
    views = [built.robot_view(i) for i in range(len(presets))]
    phys = scenario.physics
    # The progress in simulated seconds of one robot: each seeded build's calibration and
    # constraint runs, then every robot's episode.
    t_run = phys.t_end if t_end is None else t_end
    t_cal = sum(MAP_RUNS) * Timing().duration
    weights = [t_cal * (p != get_preset(p.name)) for p in presets] + [len(presets) * t_run]
    parts = stages(progress, weights)
    imaps, limits, sources = [], [], []
    for v, p, stage in zip(views, presets, parts, strict=False):
        imap, u_max, source = robot_maps(p, v, scenario, nthread=nthread, progress=stage)
        u_max, source = capped(u_max, source, phys)
        imaps.append(imap)
        limits.append(u_max)
        sources.append(source)
    u_max = np.stack(limits)
    settings = loop_settings(phys, t_run)
    nav = checked_navigation(scenario)
    a = np.maximum(scenario.controller.a,
                   a_for_period(nav, u_max, settings.control_period,
                                      target=GOAL_DECAY_PER_PERIOD))
    try:
        law = dataclasses.replace(scenario.make_controller(kind, nav), u_max=u_max, a=a)
        if law.line_search is not None:  # held for the loop's control period
            law = dataclasses.replace(law, line_search=dataclasses.replace(
                law.line_search, dt=settings.control_period))
        if kind == "favoured":
            law = dataclasses.replace(law, hysteresis=np.maximum(PHYSICS_HYSTERESIS,
                                                                 law.hysteresis))
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    cameras = team_cameras(dataclasses.replace(scenario.camera, seed=seed), built,
                           world.worlds[0])
    sensing = [sensing_with(scenario, v, c) for v, c in zip(views, cameras, strict=True)]
    # [physics] drive means for each robot what it means for one (closed_loop.episodes).
    maps = [drive_map(kind, scenario, v, m) for v, m in zip(views, imaps, strict=True)]
    res = run_team(built, law, maps, world=world, starts=scenario.starts,
                   goals=scenario.goals, settings=settings, label=kind, sensing=sensing,
                   nthread=nthread, progress=parts[-1])
    robots = []
    run = run_identity(dict(kind=kind, scenario=scenario.name, t_end=t_run, seed=seed,
                            presets=[dataclasses.asdict(p) for p in presets],
                            u_max=u_max.tolist()), [r.trajectory for r in res.robots])
    for i, r in enumerate(res.robots):
        tr = r.trajectory
        meta = dict(tr.meta, world=world_to_meta(world.worlds[i]), goal=r.goal.tolist(),
                    controller=kind, scenario=scenario.name, u_max=u_max[i].tolist(),
                    u_max_source=sources[i], run=run)
        robots.append(dataclasses.replace(r, trajectory=dataclasses.replace(tr, meta=meta)))
    return dataclasses.replace(res, robots=tuple(robots), extra=dict(
        u_max=u_max.tolist(), u_max_source=sources,
        presets=[p.name for p in presets], seeds=[p.seed for p in presets],
        a=[float(v) for v in np.atleast_1d(law.a)]))


def run_identity(settings: dict, trajectories: Sequence[Trajectory]) -> str:
    """The identity of a team run, in every robot's file (``meta['run']``; render checks it).

    sha256 (hex, 32 digits) of the run's settings and every robot's recorded poses: the same for
    the same run (it is deterministic), different for runs of other laws, drives or settings
    even with the same sample times.
    """
    h = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode())
    for tr in trajectories:
        h.update(np.ascontiguousarray(tr.pose, dtype=np.float64).tobytes())
    return h.hexdigest()[:32]


def save_team(result: TeamResult, folder: pathlib.Path, stem: str) -> list[pathlib.Path]:
    """Write a team run's files, atomically.

    Each robot's physics trajectory is ``{stem}_robot{i}.npz`` (``stickslip render`` takes them
    all, into one scene) and the control-rate log of every robot is ``{stem}.npz``.

    Returns:
        The paths: the log first, then the trajectories in robot order.
    """
    trajs = [r.trajectory.save(folder / f"{stem}_robot{i}.npz")
             for i, r in enumerate(result.robots)]
    stack = {k: np.stack([getattr(r, k) for r in result.robots], axis=1)
             for k in ("pose", "used", "measured", "u", "direction", "distance", "clearance")}
    stack["q"] = stack.pop("pose")
    log = write_team_log(folder / f"{stem}.npz", dict(
        t=result.t, **stack, pairwise_clearance=result.pairwise_clearance, pairs=result.pairs,
        goal=result.goals, radius=result.radii), result.summary())
    return [log, *trajs]
