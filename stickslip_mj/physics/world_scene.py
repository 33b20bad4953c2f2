"""The navigation scene: the robots' model with a sphere world's obstacles and boundary as bodies.

Obstacles become static cylinders (or, for the experiment, an immobilised second robot whose
disc is the obstacle) and the workspace boundary a ring of wall segments, all built with
``mujoco.MjSpec``. A collision disc of the platform's radius (``platform_bumper``) is added to
each robot; it collides with the obstacles, the wall and the other robots' bumpers only
(contype/conaffinity bits 2), never with the plate or the feet, so the stick-slip contacts are
unchanged. A contact sensor on each bumper (``bumper_contact``) records any touch, so collisions
are read from MuJoCo's contacts rather than inferred from the pose.

Several robots share one scene (:func:`build_team_model`): the first keeps the names of
``miniman3.xml``, robot i > 0 is the same file attached with the name prefix ``r{i}/``, each
with its own preset, its own feet on the one plate, and its own six channels of ctrl. One top
camera tells them apart by their LEDs: robot i's fourth LED sits at its own angle
(:func:`led3_position`), so each robot carries its own pattern.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence

import mujoco
import numpy as np

from controllers import SphereWorld
from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import (
    BUMPER_GROUP,
    FOOT_GEOMS,
    FOOT_PAIRS,
    ROBOT_XML,
    SCENE_XML,
    BuiltModel,
    RobotSlot,
    apply_numerics,
    apply_robot,
    files_hash,
    finish_model,
    load_spec,
)
from stickslip_mj.physics.params import Preset, get_preset, validate_preset

WALL_SEGMENTS = 24  # a 60 mm ring in 24 chords deviates by at most 0.5 mm
OBSTACLE_HEIGHT = 0.010  # m, tall enough to meet the platform (centre 15.5 mm up)
# Robots are settled this far apart on x before they are placed (physics.sim.settled_state):
# two platform diameters of the largest preset range (13 mm radius), so no foot meets another.
REST_SPACING = 0.06  # m
# Most robots in one scene: MiCRoN's largest team (controllers.scenario.MAX_ROBOTS).
MAX_SCENE_ROBOTS = 10
# The fourth LED of robot i is on a 3.5 mm circle about the platform centre at
# -90 deg + i * 36 deg (robot 0: miniman3.xml's (0, -3.5 mm)). Neighbouring patterns then differ
# by one LED moved 2 * 3.5 mm * sin 18 deg = 2.2 mm, a rigid-fit residual of about 0.9 mm, far
# above the camera's fit tolerance (0.5 mm, closed_loop.camera.FIT_TOLERANCE): a robot's
# pattern fits only that robot's LEDs.
LED3_RADIUS = 0.0035  # m
LED3_STEP = 2 * math.pi / MAX_SCENE_ROBOTS  # rad
# Most obstacles the scene takes: measured, 1000 obstacle bodies compile in 0.03 s and step at
# about 0.12 ms per timestep (0.03 ms with 100); near 2000 MuJoCo's default memory arena
# overflows in the broad phase (mj_stackAlloc).
MAX_SCENE_OBSTACLES = 1000


def _disc_list(world: SphereWorld) -> tuple[tuple[float, float, float], tuple[list]]:
    ws = world.workspace
    obstacles = [(float(o.center[0]), float(o.center[1]), float(o.radius))
                 for o in world.obstacles]
    return (float(ws.center[0]), float(ws.center[1]), float(ws.radius)), obstacles


def add_bumper(spec: mujoco.MjSpec, slot: RobotSlot) -> None:
    """A robot's collision disc and its contact sensor (``{prefix}bumper_contact``)."""
    robot = slot.preset.robot
    plat = spec.body(slot.prefix + "platform")
    bumper = plat.add_geom()
    bumper.name = slot.prefix + "platform_bumper"
    bumper.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    bumper.size = [robot.platform_radius, robot.platform_thickness / 2, 0.0]
    bumper.contype = BUMPER_GROUP
    bumper.conaffinity = BUMPER_GROUP  # the other robots' bumpers
    bumper.condim = 1
    bumper.density = 0.0
    bumper.group = 3
    bumper.rgba = [0.8, 0.8, 0.2, 0.0]
    sensor = spec.add_sensor()
    sensor.name = slot.prefix + "bumper_contact"
    sensor.type = mujoco.mjtSensor.mjSENS_CONTACT
    sensor.objtype = mujoco.mjtObj.mjOBJ_GEOM
    sensor.objname = bumper.name
    sensor.intprm = np.array([1, 0, 1])  # data "found", reduce none, num 1 (as the XML compiles)


def add_world(spec: mujoco.MjSpec, preset: Preset, world: SphereWorld, *,
              obstacle_kind: str = "disc") -> None:
    """Add the obstacles and the boundary of ``world`` (a controllers.SphereWorld)."""
    mat = spec.add_material()
    mat.name = "obstacle"
    mat.rgba = [0.25, 0.45, 0.85, 0.55]
    wall_mat = spec.add_material()
    wall_mat.name = "wall"
    wall_mat.rgba = [0.2, 0.2, 0.2, 0.8]
    (cx, cy, r0), obstacles = _disc_list(world)
    wb = spec.worldbody
    for i, (x, y, r) in enumerate(obstacles):
        body = wb.add_body()
        body.name = f"obstacle{i}"
        body.pos = [x, y, 0.0]
        if obstacle_kind == "robot":
            _add_robot_replica(spec, body, preset, r)
        else:
            g = body.add_geom()
            g.name = f"obstacle{i}"
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = [r, OBSTACLE_HEIGHT, 0.0]
            g.pos = [0.0, 0.0, OBSTACLE_HEIGHT]
            g.material = "obstacle"
            _collides_with_bumper(g)
    wall = wb.add_body()
    wall.name = "boundary"
    wall.pos = [cx, cy, 0.0]
    seg = 2 * math.pi * r0 / WALL_SEGMENTS
    for k in range(WALL_SEGMENTS):
        a = 2 * math.pi * k / WALL_SEGMENTS
        g = wall.add_geom()
        g.name = f"boundary{k}"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [0.0005, seg / 2 * 1.02, OBSTACLE_HEIGHT / 2]
        g.pos = [(r0 + 0.0005) * math.cos(a), (r0 + 0.0005) * math.sin(a), OBSTACLE_HEIGHT / 2]
        g.quat = [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
        g.material = "wall"
        _collides_with_bumper(g)


def led3_position(robot: int) -> tuple[float, float]:
    """Where robot ``robot``'s fourth LED is in its platform's x-y, m (see LED3_STEP)."""
    a = -math.pi / 2 + robot * LED3_STEP
    return LED3_RADIUS * math.cos(a), LED3_RADIUS * math.sin(a)


def attach_robot(spec: mujoco.MjSpec, slot: RobotSlot, robot: int) -> None:
    """Robot ``miniman3.xml`` with its preset, attached at its rest place under its prefix.

    Its fourth LED is moved to its own place (:func:`led3_position`), and its feet get their
    contact pairs with the plate (and the exclusion of their own contacts with the world) and
    contact sensors on it, as the scene gives the first robot's.
    """
    child = load_spec(ROBOT_XML)
    apply_robot(child, slot.preset)
    x, y = led3_position(robot)
    for element in (child.geom("led3"), child.site("led3")):
        element.pos = [x, y, element.pos[2]]
    frame = spec.worldbody.add_frame()
    frame.pos = [slot.rest_xy[0], slot.rest_xy[1], 0.0]
    spec.attach(child, prefix=slot.prefix, frame=frame)
    for foot, name in zip(FOOT_GEOMS, FOOT_PAIRS, strict=True):
        # condim, then solref/solimp/friction/solreffriction from the preset (finish_model).
        spec.add_pair(name=slot.prefix + name, geomname1="plate", geomname2=slot.prefix + foot,
                      condim=3)
        spec.add_exclude(bodyname1="world", bodyname2=slot.prefix + foot)
        sensor = spec.add_sensor()
        sensor.name = f"{slot.prefix}{foot}_contact"
        sensor.type = mujoco.mjtSensor.mjSENS_CONTACT
        sensor.objtype = sensor.reftype = mujoco.mjtObj.mjOBJ_GEOM
        sensor.objname = slot.prefix + foot
        sensor.refname = "plate"
        sensor.intprm = np.array([3, 0, 1])  # data "found force", reduce none, num 1


def _collides_with_bumper(g) -> None:
    g.contype = 0
    g.conaffinity = BUMPER_GROUP
    g.condim = 1


def _add_robot_replica(spec: mujoco.MjSpec, body, preset: Preset, radius: float) -> None:
    """An immobilised second robot: platform and tubes (visual) and its disc (collision)."""
    robot = preset.robot
    h = robot.foot_radius + robot.tube.length + robot.platform_thickness / 2
    vis = body.add_geom()
    vis.name = f"{body.name}_platform"
    vis.type = mujoco.mjtGeom.mjGEOM_MESH
    vis.meshname = "platform"
    vis.pos = [0.0, 0.0, h]
    vis.contype = vis.conaffinity = 0
    vis.group = 2
    vis.rgba = [0.55, 0.55, 0.6, 1.0]
    for i, (lx, ly) in enumerate(robot.leg_positions()):
        t = body.add_geom()
        t.name = f"{body.name}_tube{i}"
        t.type = mujoco.mjtGeom.mjGEOM_MESH
        t.meshname = "tube"
        t.pos = [lx, ly, robot.foot_radius]
        t.contype = t.conaffinity = 0
        t.group = 2
        t.rgba = [0.22, 0.22, 0.24, 1.0]
    disc = body.add_geom()
    disc.name = body.name
    disc.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    disc.size = [radius, robot.platform_thickness / 2 + 0.002, 0.0]
    disc.pos = [0.0, 0.0, h]
    disc.rgba = [0.25, 0.45, 0.85, 0.25]
    _collides_with_bumper(disc)


def build_navigation_model(preset: Preset | str, world: SphereWorld, *, obstacle_kind: str = "disc",
                           scene: pathlib.Path = SCENE_XML) -> BuiltModel:
    """Compile the scene with a preset and a sphere world's obstacles and boundary.

    Args:
        preset: Preset or name.
        world: a controllers.SphereWorld (physical radii are used for the bodies).
        obstacle_kind: "disc" (static cylinders) or "robot" (an immobilised robot per obstacle).
        scene: the scene XML.

    Raises:
        UserError: unknown preset or obstacle kind, more than MAX_SCENE_OBSTACLES obstacles,
            or a model that does not compile.
    """
    return build_team_model([preset], world, obstacle_kind=obstacle_kind, scene=scene)


def build_team_model(presets: Sequence[Preset | str], world: SphereWorld | None, *,
                     obstacle_kind: str = "disc", scene: pathlib.Path = SCENE_XML) -> BuiltModel:
    """Compile one scene with several robots (one per preset) in a sphere world.

    Robot 0 keeps the element names of ``miniman3.xml``; robot i > 0 has the prefix ``r{i}/``
    (:attr:`BuiltModel.robots`). The solver options are robot 0's preset's, and every preset
    must have the same numerics (one timestep for the scene).

    Args:
        presets: one Preset or preset name per robot (1 to MAX_SCENE_ROBOTS).
        world: a controllers.SphereWorld (its workspace and obstacles; physical radii), or
            None for the robots and their bumpers alone (a replay).
        obstacle_kind: "disc" (static cylinders) or "robot" (an immobilised robot per obstacle).
        scene: the scene XML.

    Raises:
        UserError: unknown preset or obstacle kind, too many robots or obstacles, presets with
            different numerics, or a model that does not compile.
    """
    if obstacle_kind not in ("disc", "robot"):
        raise UserError(f"unknown obstacle kind {obstacle_kind!r}; accepted: disc, robot")
    if world is not None and len(world.obstacles) > MAX_SCENE_OBSTACLES:
        raise UserError(f"{len(world.obstacles)} obstacles are more than the "
                        f"{MAX_SCENE_OBSTACLES} the MuJoCo scene takes; use the kinematic model "
                        f"or fewer obstacles")
    if not 1 <= len(presets) <= MAX_SCENE_ROBOTS:
        raise UserError(f"{len(presets)} robots are not accepted in one scene; give 1 to "
                        f"{MAX_SCENE_ROBOTS}")
    presets = [get_preset(p) if isinstance(p, str) else p for p in presets]
    for p in presets:
        validate_preset(p)
        if p.numerics != presets[0].numerics:
            raise UserError(f"robots of one scene need the same numerics; preset {p.name!r} "
                            f"differs from {presets[0].name!r}")
    slots = [RobotSlot(f"r{i}/" if i else "", p, (i * REST_SPACING, 0.0))
             for i, p in enumerate(presets)]
    spec = load_spec(scene)
    apply_numerics(spec, presets[0])
    apply_robot(spec, presets[0])
    for i, slot in enumerate(slots[1:], start=1):
        attach_robot(spec, slot, i)
    for slot in slots:
        add_bumper(spec, slot)
    if world is not None:
        add_world(spec, presets[0], world, obstacle_kind=obstacle_kind)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise UserError(f"navigation scene does not compile: {str(exc).splitlines()[0]}"
                        ) from None
    finish_model(model, slots)
    return BuiltModel(model=model, preset=presets[0], model_hash=files_hash(scene), scene=scene,
                      robots=tuple(slots))
