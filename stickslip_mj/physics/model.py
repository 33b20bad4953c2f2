"""Build the MuJoCo model of a preset from ``models/miniman3`` with ``mujoco.MjSpec``."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resources import MODEL_DIR
from stickslip_mj.physics.params import Preset, get_preset, validate_preset

SCENE_XML = MODEL_DIR / "scene.xml"
ROBOT_XML = MODEL_DIR / "miniman3.xml"

LEGS = (0, 1, 2)
AXES = ("radial", "tangential")
# Actuator and joint names in control order: leg0_radial, leg0_tangential, leg1_radial, ...
CHANNELS = tuple(f"leg{i}_{a}" for i in LEGS for a in AXES)
FOOT_GEOMS = tuple(f"foot{i}" for i in LEGS)
# The feet touch the plate through explicit contact pairs (scene.xml; world_scene.attach_robot for
# the other robots of a team), so that the friction rows get their own reference damping.
FOOT_PAIRS = tuple(f"{foot}_plate" for foot in FOOT_GEOMS)
# The friction rows' closed-loop gain per step (friction_solref): 1 sticks a held foot in one step
# (deadbeat); above 2 the rows overshoot every step and a stuck foot chatters at mu N.
FRICTION_GAIN = 1.0
# contype/conaffinity bit of the collision discs (bumpers) of robots, obstacles and walls: never
# set on the plate or the feet, so the stick-slip contacts do not see them
# (stickslip_mj.physics.world_scene).
BUMPER_GROUP = 2


@dataclass(frozen=True)
class RobotSlot:
    """One robot of a scene: the prefix of its element names and what it was built from.

    Attributes:
        prefix: prepended to every element name of the robot ("" for the first robot, whose
            elements keep the names of ``miniman3.xml``; ``"r1/"``, ... for the others).
        preset: the robot's preset.
        rest_xy: where the robot is settled before it is placed, m (apart from the others).
    """

    prefix: str
    preset: Preset
    rest_xy: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class RobotAddress:
    """Where one robot's state, controls and sensors are in a compiled model.

    Attributes:
        root: qpos address of its free joint.
        legs: qpos addresses of its six leg joints, in CHANNELS order, (6,).
        leg_dofs: dof addresses of the same joints, (6,).
        channels: its actuator indices (a slice of ctrl), in CHANNELS order.
        foot_sensors: sensordata addresses of its three foot contact sensors ("found",
            then the force), or None where the model has none.
        bumper: sensordata address of its bumper contact sensor, or None (no world added).
    """

    root: int
    legs: np.ndarray
    leg_dofs: np.ndarray
    channels: slice
    foot_sensors: tuple[int, ...] | None
    bumper: int | None


def robot_address(model: mujoco.MjModel, prefix: str = "") -> RobotAddress:
    """The addresses of the robot whose element names start with ``prefix``, read by name.

    Raises:
        ValueError: its actuators are not six consecutive controls in CHANNELS order.
    """
    joints = [model.joint(prefix + n).id for n in CHANNELS]
    acts = [model.actuator(prefix + n).id for n in CHANNELS]
    if acts != list(range(acts[0], acts[0] + len(CHANNELS))):
        raise ValueError(f"the actuators of robot {prefix!r} are not consecutive: {acts}")

    def sensor(name: str) -> int | None:
        try:
            return int(model.sensor(prefix + name).adr[0])
        except KeyError:
            return None

    feet = [sensor(f"{f}_contact") for f in FOOT_GEOMS]
    return RobotAddress(
        root=int(model.jnt_qposadr[model.joint(prefix + "root").id]),
        legs=np.array([model.jnt_qposadr[j] for j in joints]),
        leg_dofs=np.array([model.jnt_dofadr[j] for j in joints]),
        channels=slice(acts[0], acts[0] + len(CHANNELS)),
        foot_sensors=None if None in feet else tuple(feet), bumper=sensor("bumper_contact"))


@dataclass(frozen=True)
class BuiltModel:
    """A compiled model and what it was built from.

    Attributes:
        model: the compiled MjModel.
        preset: the preset applied.
        model_hash: sha256 over the model files (XML and meshes), hex.
        scene: path of the scene XML.
        robots: the robots of the scene, one slot each (default: one robot, the preset's,
            with the names of ``miniman3.xml``); ``preset`` is the first robot's.
    """

    model: mujoco.MjModel
    preset: Preset
    model_hash: str
    scene: pathlib.Path
    robots: tuple[RobotSlot, ...] = ()

    def __post_init__(self) -> None:
        if not self.robots:
            object.__setattr__(self, "robots", (RobotSlot("", self.preset),))

    def address(self, robot: int = 0) -> RobotAddress:
        """Where robot ``robot``'s state, controls and sensors are (:func:`robot_address`)."""
        return robot_address(self.model, self.robots[robot].prefix)

    def qpos_address(self, joint: str) -> int:
        """Address in qpos of a joint of the first robot, by its name in ``miniman3.xml``."""
        return int(self.model.jnt_qposadr[self.model.joint(self.robots[0].prefix + joint).id])

    def robot_view(self, robot: int) -> BuiltModel:
        """Robot ``robot`` of the scene as the first and only one.

        The same compiled model, with that robot's preset: for the provenance checks of its
        maps, and for its camera.
        """
        slot = self.robots[robot]
        return dataclasses.replace(self, preset=slot.preset, robots=(slot,))


def files_hash(scene: pathlib.Path = SCENE_XML) -> str:
    """sha256 over every file of the model folder that the scene uses (XML and assets)."""
    folder = scene.parent
    h = hashlib.sha256()
    paths = sorted([*folder.glob("*.xml"), *(folder / "assets").glob("*")])
    for p in paths:
        h.update(p.relative_to(folder).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def load_spec(scene: pathlib.Path = SCENE_XML) -> mujoco.MjSpec:
    """Parse the scene into an MjSpec.

    Raises:
        UserError: if the file is missing or does not parse.
    """
    if not scene.is_file():
        raise UserError(f"model file {scene} does not exist")
    try:
        return mujoco.MjSpec.from_file(str(scene))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "parse error"
        raise UserError(f"model file {scene} does not compile: {first}") from None


def apply_preset(spec: mujoco.MjSpec, preset: Preset) -> None:
    """Write the preset's parameters into the scene's spec, by element name."""
    apply_numerics(spec, preset)
    apply_robot(spec, preset)


def apply_numerics(spec: mujoco.MjSpec, preset: Preset) -> None:
    """The solver options and the plate's impedance of the preset (the scene's part)."""
    num = preset.numerics
    opt = spec.option
    opt.timestep = num.timestep
    opt.impratio = num.impratio
    opt.noslip_iterations = num.noslip_iterations
    opt.tolerance = num.tolerance
    opt.iterations = num.iterations
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # Numerics.integrator is one of params.INTEGRATORS, MuJoCo's names (validated).
    opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{num.integrator.upper()}")
    opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{num.solver.upper()}")  # params.SOLVERS
    _element(spec.geom, "geom", "plate").solimp = _solimp(preset)


def _solimp(preset: Preset) -> list[float]:
    d = preset.numerics.contact_impedance
    return [d, d, 0.001, 0.5, 2.0]


def apply_robot(spec: mujoco.MjSpec, preset: Preset) -> None:
    """The preset's robot (sizes, masses, legs, feet, actuators) written into its elements."""
    robot, tube, amp, imp = (preset.robot, preset.robot.tube, preset.amplifier,
                             preset.imperfections)
    solimp = _solimp(preset)
    plat = _element(spec.body, "body", "platform")
    height = robot.foot_radius + tube.length + robot.platform_thickness / 2
    plat.pos = [0.0, 0.0, height]
    plat.mass = robot.platform_mass
    plat.inertia = list(robot.platform_inertia)
    plat.ipos = list(imp.com_offset)
    legs = robot.leg_positions()
    for i in LEGS:
        leg = _element(spec.body, "body", f"leg{i}")
        leg.pos = [legs[i, 0], legs[i, 1], -robot.platform_thickness / 2]
        _element(spec.body, "body", f"foot{i}").pos = [0.0, 0.0, -tube.length]
        _element(spec.body, "body", f"foot{i}").mass = robot.tip_mass
        _element(spec.geom, "geom", f"tube{i}").pos = [0.0, 0.0, -tube.length]
        foot = _element(spec.geom, "geom", f"foot{i}")
        foot.size = [robot.foot_radius, 0.0, 0.0]
        foot.friction = [robot.friction * imp.friction_scale[i], 0.0, 0.0]
        foot.solimp = solimp
        # Electrode axes: radial and tangential at the leg's angle, turned by the misalignment.
        ang = robot.leg_angles[i] + imp.electrode_angle[i]
        c, s = math.cos(ang), math.sin(ang)
        for axis, direction in (("radial", (c, s, 0.0)), ("tangential", (-s, c, 0.0))):
            joint = _element(spec.joint, "joint", f"leg{i}_{axis}")
            joint.axis = list(direction)
            stiffness = np.zeros(len(joint.stiffness))
            stiffness[0] = tube.stiffness
            joint.stiffness = stiffness
            damping = np.zeros(len(joint.damping))
            damping[0] = robot.tube_damping
            joint.damping = damping
            act = _element(spec.actuator, "actuator", f"leg{i}_{axis}")
            gain = np.zeros(10)
            gain[0] = tube.actuator_gain * imp.gain_scale[i]
            act.gainprm = gain
            act.ctrlrange = [-tube.rated_voltage, tube.rated_voltage]
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            dyn = np.zeros(10)
            dyn[0] = amp.bandwidth_tau
            act.dynprm = dyn


def contact_solref(model: mujoco.MjModel, preset: Preset, prefix: str = ""
                   ) -> tuple[float, float]:
    """The feet's solref in MuJoCo's stiffness/damping form, (-K, -B).

    MuJoCo's direct solref is per unit of constraint-space mass: with an impedance d << 1 the
    contact force is (K r + B v) / A, where A is MuJoCo's diagonal estimate of the contact's
    inverse inertia (the foot body's translational ``body_invweight0``, the plate being static).
    So K = k_n A and B = c_n A give the foot the normal stiffness k_n and damping c_n that
    ``Robot`` computes from the materials.
    """
    robot = preset.robot
    inv = float(model.body_invweight0[model.body(prefix + FOOT_GEOMS[0]).id][0])
    return -robot.normal_stiffness * inv, -robot.normal_damping * inv


def tangential_inverse_inertia(model: mujoco.MjModel, foot_body: str) -> float:
    """The largest tangential (x-y) inverse inertia at a foot, 1/kg, at the model's qpos0.

    The 2 x 2 block of J M^-1 J^T for the foot body's translational Jacobian: what a friction
    row of the foot's contact sees (the tip mass on its two tube slides, plus the platform).
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacp, None, model.body(foot_body).id)
    jt = jacp[:2]
    minv_jt = np.zeros_like(jt)
    mujoco.mj_solveM(model, data, minv_jt, jt)
    return float(np.linalg.eigvalsh(jt @ minv_jt.T).max())


def friction_solref(model: mujoco.MjModel, preset: Preset, prefix: str = ""
                    ) -> tuple[float, float]:
    """The friction rows' solref (solreffriction) in MuJoCo's stiffness/damping form, (-K, -B).

    A friction row has no position error, so its reference acceleration is -b v_t with
    b = B / d (d the impedance). Solved against its regulariser R_f, the row's velocity after one
    step is v_t (1 - g) with the closed-loop gain g = b dt A_t / (A_t + R_f), where A_t is the
    row's inverse inertia (:func:`tangential_inverse_inertia`) and
    R_f = (1 - d) / d * w / impratio (MuJoCo's regulariser from the diagonal estimate w, the
    foot's ``body_invweight0``). With the normal row's damping (the old model, B = c_n w) g is
    15 at 2 us and impratio 100: the row overshoots, the force hits the cone every step and a
    stuck foot chatters at +-mu N (docs/contact.md). This sets g = FRICTION_GAIN (1: a held foot
    is stuck again after one step), so the friction force is whatever holds the foot, up to mu N.

    Returns:
        (-K, -B) with K the normal row's (no effect on a friction row) and B as above.
    """
    k, _ = contact_solref(model, preset, prefix)
    num = preset.numerics
    d = num.contact_impedance
    w = float(model.body_invweight0[model.body(prefix + FOOT_GEOMS[0]).id][0])
    a_t = tangential_inverse_inertia(model, prefix + FOOT_GEOMS[0])
    r_f = (1.0 - d) / d * w / num.impratio
    b = FRICTION_GAIN * (a_t + r_f) / (num.timestep * a_t)
    return k, -b * d


def friction_row_gains(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Each contact's two friction rows' closed-loop gain per step, b dt A / (A + R), (ncon, 2).

    Read off MuJoCo's own constraint data at ``data``'s state (after ``mj_forward``, dense
    Jacobian): A the row's inverse inertia J M^-1 J^T, R its regulariser ``efc_R`` and b its
    damping ``efc_KBIP[:, 1]``. The design sets it to FRICTION_GAIN (:func:`friction_solref`).
    """
    jac = data.efc_J.reshape(data.nefc, model.nv)
    minv_jt = np.zeros_like(jac)
    mujoco.mj_solveM(model, data, minv_jt, jac)
    a = np.einsum("ij,ij->i", jac, minv_jt)
    gain = data.efc_KBIP[:, 1] * model.opt.timestep * a / (a + data.efc_R)
    rows = [[data.contact.efc_address[c] + j for j in (1, 2)] for c in range(data.ncon)]
    return gain[np.array(rows, dtype=int).reshape(-1, 2)]


def finish_model(model: mujoco.MjModel, robots: Preset | Sequence[RobotSlot]) -> None:
    """Set what needs the compiled model: the contact of every robot's feet on the plate.

    Each foot's pair with the plate (FOOT_PAIRS) gets its robot's preset's stiffness and damping
    (:func:`contact_solref`), the friction rows' own damping (:func:`friction_solref`), the
    impedance, and the foot geom's friction (the preset's, with the build's imperfection). The
    foot and plate geoms carry the same solref for the record; their own contacts are excluded.
    """
    slots = [RobotSlot("", robots)] if isinstance(robots, Preset) else list(robots)
    for slot in slots:
        solref = contact_solref(model, slot.preset, slot.prefix)
        fric = friction_solref(model, slot.preset, slot.prefix)
        solimp = _solimp(slot.preset)
        for foot, pair in zip(FOOT_GEOMS, FOOT_PAIRS, strict=True):
            gid = model.geom(slot.prefix + foot).id
            model.geom_solref[gid] = solref
            pid = model.pair(slot.prefix + pair).id
            model.pair_solref[pid] = solref
            model.pair_solreffriction[pid] = fric
            model.pair_solimp[pid] = solimp
            mu = model.geom_friction[gid][0]
            model.pair_friction[pid] = [mu, mu, 0.0, 0.0, 0.0]
    model.geom_solref[model.geom("plate").id] = contact_solref(model, slots[0].preset,
                                                               slots[0].prefix)



def _element(find, kind: str, name: str):
    element = find(name)
    if element is None:
        raise KeyError(f"no {kind} named {name!r}")
    return element


def build_model(preset: Preset | str = "as-built", *, scene: pathlib.Path = SCENE_XML
                ) -> BuiltModel:
    """Compile the scene with a preset's parameters applied through MjSpec.

    Args:
        preset: a Preset or a preset name.
        scene: the scene XML (default: the shipped ``models/miniman3/scene.xml``).

    Returns:
        The compiled model with its provenance.

    Raises:
        UserError: unknown preset, missing model file, or a model that does not compile.
    """
    if isinstance(preset, str):
        preset = get_preset(preset)
    validate_preset(preset)
    spec = load_spec(scene)
    try:
        apply_preset(spec, preset)
    except KeyError as exc:
        raise UserError(f"model file {scene} lacks an element the preset sets: {exc.args[0]}"
                        ) from None
    try:
        model = spec.compile()
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "compile error"
        raise UserError(f"model file {scene} does not compile: {first}") from None
    finish_model(model, preset)
    return BuiltModel(model=model, preset=preset, model_hash=files_hash(scene), scene=scene)
