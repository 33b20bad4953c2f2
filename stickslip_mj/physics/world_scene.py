"""The navigation scene: the robot's model with a sphere world's obstacles and boundary as bodies.

Obstacles become static cylinders (or, for the experiment, an immobilised second robot whose
disc is the obstacle) and the workspace boundary a ring of wall segments, all built with
``mujoco.MjSpec``. A collision disc of the platform's radius (``platform_bumper``) is added to the
robot; it collides with the obstacles and the wall only (contype/conaffinity bits 2), never with
the plate or the feet, so the stick-slip contacts are unchanged. A contact sensor on the bumper
(``bumper_contact``) records any touch, so collisions are read from MuJoCo's contacts rather
than inferred from the pose.
"""

from __future__ import annotations

import math
import pathlib

import mujoco
import numpy as np

from controllers import SphereWorld
from stickslip_mj.errors import UserError
from stickslip_mj.physics.model import (
    SCENE_XML,
    BuiltModel,
    apply_preset,
    files_hash,
    finish_model,
    load_spec,
)
from stickslip_mj.physics.params import Preset, get_preset, validate_preset

WALL_SEGMENTS = 24  # a 60 mm ring in 24 chords deviates by at most 0.5 mm
OBSTACLE_HEIGHT = 0.010  # m, tall enough to meet the platform (centre 15.5 mm up)
BUMPER_GROUP = 2  # contype/conaffinity bit of the bumper / obstacle pair
# Most obstacles the scene takes: measured, 1000 obstacle bodies compile in 0.03 s and step at
# about 0.12 ms per timestep (0.03 ms with 100); near 2000 MuJoCo's default memory arena
# overflows in the broad phase (mj_stackAlloc).
MAX_SCENE_OBSTACLES = 1000


def _disc_list(world: SphereWorld) -> tuple[tuple[float, float, float], tuple[list]]:
    ws = world.workspace
    obstacles = [(float(o.center[0]), float(o.center[1]), float(o.radius))
                 for o in world.obstacles]
    return (float(ws.center[0]), float(ws.center[1]), float(ws.radius)), obstacles


def add_world(spec: mujoco.MjSpec, preset: Preset, world: SphereWorld, *,
              obstacle_kind: str = "disc") -> None:
    """Add the bumper, the obstacles and the boundary of ``world`` (a controllers.SphereWorld)."""
    robot = preset.robot
    plat = spec.body("platform")
    bumper = plat.add_geom()
    bumper.name = "platform_bumper"
    bumper.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    bumper.size = [robot.platform_radius, robot.platform_thickness / 2, 0.0]
    bumper.contype = BUMPER_GROUP
    bumper.conaffinity = 0
    bumper.condim = 1
    bumper.density = 0.0
    bumper.group = 3
    bumper.rgba = [0.8, 0.8, 0.2, 0.0]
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
    sensor = spec.add_sensor()
    sensor.name = "bumper_contact"
    sensor.type = mujoco.mjtSensor.mjSENS_CONTACT
    sensor.objtype = mujoco.mjtObj.mjOBJ_GEOM
    sensor.objname = "platform_bumper"
    sensor.intprm = np.array([1, 0, 1])  # data "found", reduce none, num 1 (as the XML compiles)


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
    if obstacle_kind not in ("disc", "robot"):
        raise UserError(f"unknown obstacle kind {obstacle_kind!r}; accepted: disc, robot")
    if len(world.obstacles) > MAX_SCENE_OBSTACLES:
        raise UserError(f"{len(world.obstacles)} obstacles are more than the "
                        f"{MAX_SCENE_OBSTACLES} the MuJoCo scene takes; use the kinematic model "
                        f"or fewer obstacles")
    if isinstance(preset, str):
        preset = get_preset(preset)
    validate_preset(preset)
    spec = load_spec(scene)
    apply_preset(spec, preset)
    add_world(spec, preset, world, obstacle_kind=obstacle_kind)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise UserError(f"navigation scene does not compile: {str(exc).splitlines()[0]}"
                        ) from None
    finish_model(model, preset)
    return BuiltModel(model=model, preset=preset, model_hash=files_hash(scene), scene=scene)
