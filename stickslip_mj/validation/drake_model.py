"""The robot of a ``Preset`` as a Drake MultibodyPlant, driven open loop by the project's drive.

The same robot as ``stickslip_mj.physics.model`` builds for MuJoCo, from the same preset: a free
platform (its mass, inertia and centre of mass), three tube tips (the modal tip mass, rotary
inertia 1e-12 kg m^2 as in ``miniman3.xml``) each on two prismatic joints along the leg's radial
and tangential electrode axes (turned by the build's misalignment) with the tube's bending
spring (``PrismaticSpring``, 3 Y I / L^3) and damper (the joint damping, sqrt(k m_tip) / Q_m), a
joint actuator per electrode pair with force ``k g (gain scale) v_f``, and a ruby sphere on each
tip touching a half-space plate. The second prismatic joint of a leg sits on a massless
intermediate body, so the tip carries both slides as MuJoCo's two slide joints on one body do.

The drive is the project's: :class:`stickslip_mj.physics.drive.Drive` through
:func:`stickslip_mj.physics.sim.open_loop_voltages` (the same soft start, chunking and DAC
quantisation, so the channel voltages equal MuJoCo's to the bit at the same timestep), then the
amplifier's first-order filter discretised exactly as MuJoCo's ``filterexact`` (the force of
step k uses the filter state before the step's update). The actuator forces enter the plant as a
zero-order hold, one value per step.

The contact (``DrakeNumerics``): Drake's discrete solver (SAP) with compliant point contact. Its
normal force is linear in the penetration, with the stiffness k_n of ``Robot.normal_stiffness``:
Hertz linearised at the static load in series with the tube's axial stiffness, the MuJoCo
model's. Drake has no Hertz (x^1.5) point contact; a force element of our own would have to carry
the friction too (Drake's friction cone takes its normal force from its own contact model), and
regularised friction integrated explicitly at the stuck feet (tip mass 20.5 mg, mu N 14.7 mN)
needs a stiction velocity above mu N dt / (2 m_tip) = 0.7 mm/s at the 2 us step, 3% of the body's
speed, where the convex solver holds a stuck foot to a creep of about 1 um/s. The linearisation is
the one MuJoCo makes, so the two engines differ in the numerics only. Dissipation: Hunt and
Crossley (the default, ``lagged``): f_n = k_n x (1 + d x'), with d = c_n / W (W = m g / 3), so that
about the rest the damping is c_n, the restitution's 0.97 of the MuJoCo model (an impact at
speed v rebounds with e = 1 - 2 d v / 3: 0.97 at 2.5 mm/s). ``sap`` is Drake's linear
Kelvin-Voigt damping instead (relaxation time c_n / k_n), the form MuJoCo's solref gives.
Friction: Coulomb with mu (times the build's per-foot scale), the convex solver's regularisation
set by ``stiction_tolerance`` (``lagged``/``similar``) or by the numerics (``sap``).
"""

from __future__ import annotations

import importlib.metadata
import logging
import math
from dataclasses import dataclass

import numpy as np

from stickslip_mj.core.errors import UserError

try:
    from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import (
        AddMultibodyPlantSceneGraph,
        ContactModel,
        CoulombFriction,
        DiscreteContactApproximation,
    )
    from pydrake.multibody.tree import (
        FixedOffsetFrame,
        PrismaticJoint,
        PrismaticSpring,
        RotationalInertia,
        SpatialInertia,
    )
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial
except ImportError:
    raise UserError("the Drake model needs Drake: pip install -e '.[validate]'") from None

from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import AXES, CHANNELS, LEGS
from stickslip_mj.physics.params import Preset, get_preset, validate_preset
from stickslip_mj.physics.sim import open_loop_chunks, open_loop_voltages
from stickslip_mj.physics.trajectory import Trajectory, yaw_from_quat

APPROXIMATIONS = {"lagged": DiscreteContactApproximation.kLagged,
                  "similar": DiscreteContactApproximation.kSimilar,
                  "sap": DiscreteContactApproximation.kSap}
# The tip's rotary inertia, kg m^2 (miniman3.xml: "negligible", 1e-12 on each axis).
TIP_INERTIA = 1e-12


@dataclass(frozen=True)
class DrakeNumerics:
    """Drake's settings; the defaults are chosen by the convergence study (docs/cross_engine.md).

    Attributes:
        timestep: the discrete plant's step, s.
        approximation: Drake's discrete contact approximation: ``lagged`` (Hunt-Crossley
            dissipation, the normal force lagged one step in the friction cone), ``similar``
            (Hunt-Crossley) or ``sap`` (linear Kelvin-Voigt dissipation).
        stiction_tolerance: the friction's regularisation velocity for ``lagged`` and
            ``similar``, m/s: a stuck foot holding a share s of mu N creeps at about s times it.
        record_every: keep every k-th state.
        pitch_roll_inertia_scale: the platform's pitch and roll inertia times this (1000: the
            rocking switched off, as ``benchmarks/coulomb_deficit.py`` does on MuJoCo).
    """

    timestep: float = 2.0e-6
    approximation: str = "lagged"
    stiction_tolerance: float = 1.0e-6
    record_every: int = 5
    pitch_roll_inertia_scale: float = 1.0

    def __post_init__(self) -> None:
        """Refuse settings Drake cannot run."""
        if self.approximation not in APPROXIMATIONS:
            raise UserError(f"Drake contact approximation {self.approximation!r} is not one of "
                            f"{', '.join(APPROXIMATIONS)}")
        for name in ("timestep", "stiction_tolerance", "pitch_roll_inertia_scale"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise UserError(f"Drake setting {name} = {v!r} is not accepted; give a finite "
                                f"value > 0")


def foot_frames(preset: Preset) -> tuple[np.ndarray, np.ndarray]:
    """Feet and slide axes in the platform frame: ``physics.model.apply_robot``'s geometry.

    Returns:
        Each foot centre's rest position, (3, 3), m (the leg on its circle under the platform,
        the foot a tube length below), and each channel's slide axis, (6, 3), in CHANNELS order
        (radial and tangential at the leg's angle, turned by the build's misalignment).
    """
    robot = preset.robot
    legs = robot.leg_positions()
    offsets = np.column_stack([legs, np.full(3, -robot.platform_thickness / 2
                                             - robot.tube.length)])
    axes = np.zeros((6, 3))
    for i in LEGS:
        ang = robot.leg_angles[i] + preset.imperfections.electrode_angle[i]
        c, s = math.cos(ang), math.sin(ang)
        axes[CHANNELS.index(f"leg{i}_radial")] = (c, s, 0.0)
        axes[CHANNELS.index(f"leg{i}_tangential")] = (-s, c, 0.0)
    return offsets, axes


class DrakeRobot:
    """A built Drake diagram of one robot on the plate, with what its runs need.

    Attributes:
        preset: the preset built.
        numerics: Drake's settings.
        plant: the MultibodyPlant; ``diagram`` the whole system.
        gains: actuator force per filtered volt of each channel, in CHANNELS order, (6,), N/V.
        foot_offsets: each foot centre's rest position in the platform frame, (3, 3), m.
        joint_axes: each channel's slide axis in the platform frame, (6, 3).
    """

    def __init__(self, preset: Preset, numerics: DrakeNumerics):
        self.preset, self.numerics = preset, numerics
        robot, tube, imp = preset.robot, preset.robot.tube, preset.imperfections
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=numerics.timestep)
        plant.set_discrete_contact_approximation(APPROXIMATIONS[numerics.approximation])
        plant.set_contact_model(ContactModel.kPoint)
        plant.set_stiction_tolerance(numerics.stiction_tolerance)
        ixx, iyy, izz = robot.platform_inertia
        s = numerics.pitch_roll_inertia_scale
        platform = plant.AddRigidBody("platform", SpatialInertia.MakeFromCentralInertia(
            robot.platform_mass, np.asarray(imp.com_offset, float),
            RotationalInertia(ixx * s, iyy * s, izz)))
        k_n, c_n = robot.normal_stiffness, robot.normal_damping
        props = self.contact_properties(k_n, c_n, robot.foot_load)
        self.gains = np.empty(6)
        self.foot_offsets, self.joint_axes = foot_frames(preset)
        for i in LEGS:
            offset = self.foot_offsets[i]
            axes = {a: self.joint_axes[CHANNELS.index(f"leg{i}_{a}")] for a in AXES}
            slider = plant.AddRigidBody(f"leg{i}_slider", SpatialInertia.Zero())
            tip = plant.AddRigidBody(f"foot{i}", SpatialInertia.MakeFromCentralInertia(
                robot.tip_mass, np.zeros(3), RotationalInertia(TIP_INERTIA, TIP_INERTIA,
                                                               TIP_INERTIA)))
            parents = {"radial": (platform, RigidTransform(offset)),
                       "tangential": (slider, RigidTransform())}
            children = {"radial": slider, "tangential": tip}
            mu = robot.friction * imp.friction_scale[i]
            for a in AXES:
                ch = CHANNELS.index(f"leg{i}_{a}")
                parent, x_pf = parents[a]
                frame = plant.AddFrame(_fixed_frame(f"leg{i}_{a}_mount", parent, x_pf))
                joint = plant.AddJoint(PrismaticJoint(
                    f"leg{i}_{a}", frame, children[a].body_frame(), axes[a],
                    damping=robot.tube_damping))
                plant.AddForceElement(PrismaticSpring(joint, 0.0, tube.stiffness))
                plant.AddJointActuator(f"leg{i}_{a}", joint)
                self.gains[ch] = tube.actuator_gain * imp.gain_scale[i]
            foot_props = ProximityProperties(props)
            AddContactMaterial(friction=CoulombFriction(mu, mu), properties=foot_props)
            plant.RegisterCollisionGeometry(tip, RigidTransform(), Sphere(robot.foot_radius),
                                            f"foot{i}", foot_props)
        plate_props = ProximityProperties(props)
        mu_plate = robot.friction  # the combination 2 mu1 mu2 / (mu1 + mu2) keeps a foot's own
        AddContactMaterial(friction=CoulombFriction(mu_plate, mu_plate), properties=plate_props)
        # Drake warns that a rigid half-space takes no part in deformable contact (there is none).
        log = logging.getLogger("drake")
        level = log.level
        log.setLevel(logging.ERROR)
        try:
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                            "plate", plate_props)
        finally:
            log.setLevel(level)
        plant.Finalize()
        self.plant, self.scene_graph, self.platform = plant, scene_graph, platform
        # Actuators are added in CHANNELS order: the actuation vector is the channel vector.
        order = [plant.GetJointActuatorByName(n).input_start() for n in CHANNELS]
        if order != list(range(6)):
            raise RuntimeError(f"Drake's actuation order {order} is not CHANNELS'")
        self.q_platform = platform.floating_positions_start()
        self.q_legs = np.array([plant.GetJointByName(n).position_start() for n in CHANNELS])
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        # The actuation: a zero-order hold that each run replaces (UpdateTrajectory).
        self.source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
            [0.0, 1.0], np.zeros((6, 2)))))
        builder.Connect(self.source.get_output_port(), plant.get_actuation_input_port())
        self.logger = LogVectorOutput(plant.get_state_output_port(), builder,
                                      numerics.record_every * numerics.timestep)
        self.diagram = builder.Build()

    def contact_properties(self, k_n: float, c_n: float, load: float) -> ProximityProperties:
        """Proximity properties giving a foot on the plate stiffness k_n and damping c_n at rest.

        Drake combines two geometries' point stiffnesses in series and their dissipations
        weighted by the other's stiffness: each side gets 2 k_n and the same dissipation, so the
        pair has k_n and that dissipation. Hunt-Crossley d = c_n / load damps the rest by c_n;
        SAP's relaxation time c_n / k_n is the linear damper c_n.
        """
        props = ProximityProperties()
        if self.numerics.approximation == "sap":
            AddContactMaterial(point_stiffness=2.0 * k_n, properties=props)
            props.AddProperty("material", "relaxation_time", c_n / k_n)
        else:
            AddContactMaterial(dissipation=c_n / load, point_stiffness=2.0 * k_n,
                               properties=props)
        return props

    def rest_positions(self) -> np.ndarray:
        """Generalised positions at rest on the plate at zero volts, (nq,).

        Each foot carries m g / 3 (no centre-of-mass offset: ``build`` refuses one), so each
        presses into the plate by W / k_n and the platform stands level at
        foot radius + tube + half its thickness - W / k_n; the tubes are undeflected.
        """
        robot = self.preset.robot
        q = np.zeros(self.nq)
        height = (robot.foot_radius + robot.tube.length + robot.platform_thickness / 2
                  - robot.foot_load / robot.normal_stiffness)
        q[self.q_platform:self.q_platform + 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, height]
        return q

    def rest_contacts(self, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """Hold the robot at zero volts from its rest for ``duration`` s.

        Returns:
            Each foot's normal force on the plate, (3,), N, and its penetration, (3,), m, at the
            end, from Drake's contact results (in foot order).
        """
        n = max(1, int(round(duration / self.numerics.timestep)))
        self.source.UpdateTrajectory(PiecewisePolynomial.ZeroOrderHold(
            [-0.5 * self.numerics.timestep, (n + 0.5) * self.numerics.timestep],
            np.zeros((6, 2))))
        sim = Simulator(self.diagram)
        pctx = self.plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
        self.plant.SetPositions(pctx, self.rest_positions())
        sim.Initialize()
        sim.AdvanceTo(n * self.numerics.timestep)
        contacts = self.plant.get_contact_results_output_port().Eval(pctx)
        inspector = self.scene_graph.model_inspector()
        force, depth = np.zeros(3), np.zeros(3)
        for j in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(j)
            pair = info.point_pair()
            names = {inspector.GetName(pair.id_A), inspector.GetName(pair.id_B)}
            foot = next(int(nm[-1]) for nm in names if "foot" in nm)
            force[foot] = abs(float(info.contact_force()[2]))
            depth[foot] = float(pair.depth)
        return force, depth

    def simulate(self, commands: dict[Axis, AxisCommand], duration: float, *,
                 soft_start: float = 0.0) -> Trajectory:
        """Drive the robot from rest with constant axis commands and record it.

        Args:
            commands: axis commands (as :func:`stickslip_mj.physics.sim.run_open_loop`).
            duration: simulated time, s.
            soft_start: the stepping amplitude and frequency rise from zero over this time, s.

        Returns:
            The run, sampled every ``record_every`` steps from t = 0, with the fields MuJoCo's
            runs have (no contact forces).
        """
        if not (math.isfinite(duration) and duration > 0):
            raise UserError(f"duration {duration!r} s is not accepted; give a value > 0")
        dt, k = self.numerics.timestep, self.numerics.record_every
        drive = Drive(self.preset.robot, self.preset.amplifier)
        chunks = open_loop_chunks(duration, dt, k)
        volts = np.concatenate([open_loop_voltages(drive, commands, lo, hi, dt,
                                                   soft_start=soft_start, record_every=k)
                                for lo, hi in chunks])
        n = len(volts)
        # filterexact: act_{j+1} = act_j + (v_j - act_j) (1 - exp(-dt / tau)); force_j = g act_j.
        alpha = -math.expm1(-dt / self.preset.amplifier.bandwidth_tau)
        act = np.zeros((n + 1, 6))
        for j in range(n):
            act[j + 1] = act[j] + (volts[j] - act[j]) * alpha
        force = act[:n] * self.gains
        breaks = (np.arange(n + 1) - 0.5) * dt  # step j's force holds over [t_j - dt/2, t_j + dt/2)
        self.source.UpdateTrajectory(PiecewisePolynomial.ZeroOrderHold(
            breaks, np.vstack([force, force[-1:]]).T))
        diagram, plant, logger = self.diagram, self.plant, self.logger
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        pctx = plant.GetMyMutableContextFromRoot(ctx)
        plant.SetPositions(pctx, self.rest_positions())
        plant.SetVelocities(pctx, np.zeros(self.nv))
        sim.Initialize()
        sim.AdvanceTo(n * dt)
        log = logger.FindLog(ctx)
        t, x = log.sample_times(), log.data().T
        keep = np.rint(t / (k * dt)).astype(int)
        _, first = np.unique(keep, return_index=True)
        t, x = t[first], x[first]
        q = x[:, :self.nq]
        quat = q[:, self.q_platform:self.q_platform + 4]
        pos = q[:, self.q_platform + 4:self.q_platform + 7]
        yaw = np.unwrap(yaw_from_quat(quat))
        rec = np.minimum(np.arange(len(t)) * k, n) - 1
        voltage = np.where(rec[:, None] >= 0, volts[np.maximum(rec, 0)], 0.0)
        meta = dict(kind="open-loop", soft_start=soft_start, preset=self.preset.name,
                    model_hash="drake", timestep=dt, record_every=k, engine="drake",
                    approximation=self.numerics.approximation)
        return Trajectory(t=t, pose=np.column_stack([pos[:, :2], yaw]), height=pos[:, 2].copy(),
                          leg_deflection=q[:, self.q_legs].copy(), voltage=voltage,
                          quat=quat.copy(), meta=meta)


def _fixed_frame(name: str, body, x_bf: RigidTransform) -> FixedOffsetFrame:
    return FixedOffsetFrame(name, body.body_frame(), x_bf)


def drake_version() -> str:
    """The installed Drake release."""
    return importlib.metadata.version("drake")


def build(preset: Preset | str = "nominal", numerics: DrakeNumerics = DrakeNumerics()
          ) -> DrakeRobot:
    """The Drake robot of a preset.

    Raises:
        UserError: an unknown or invalid preset, or one with a centre-of-mass offset (its rest
            on the plate is not the closed form this model starts from).
    """
    if isinstance(preset, str):
        preset = get_preset(preset)
    validate_preset(preset)
    if any(c != 0.0 for c in preset.imperfections.com_offset):
        raise UserError(f"preset {preset.name!r} has a centre-of-mass offset; the Drake model "
                        f"starts from the level rest of a robot without one")
    return DrakeRobot(preset, numerics)

