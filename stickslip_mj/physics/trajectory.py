"""The recorded trajectory of an episode, with atomic ``.npz`` save and a validating load."""

from __future__ import annotations

import math
import os
import pathlib
from dataclasses import dataclass, field

import numpy as np

from stickslip_mj.core.schema import (
    FREQUENCY_MAX,
    SPEED_MAX,
    SPIN_MAX,
    TIME_MAX,
    TIMESTEP_MAX,
    VOLTAGE_MAX,
    Array,
    Num,
    Numbers,
    Records,
    Schema,
    Section,
    Text,
)
from stickslip_mj.physics.drive import Axis

FORMAT = "stickslip_mj.trajectory"
VERSION = 1


def yaw_from_quat(quat: np.ndarray) -> np.ndarray:
    """Heading about world z of unit quaternions [w, x, y, z], (..., 4) -> (...), rad."""
    w, x, y, z = (quat[..., i] for i in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(theta: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a rotation by ``theta`` about z."""
    return np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])


def to_body(d: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World displacements [dx, dy, dtheta] (n, 3) in the body frame at headings (n,), (n, 3)."""
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)


@dataclass(frozen=True)
class Trajectory:
    """A recorded episode, sampled every ``meta['record_every']`` timesteps.

    Attributes:
        t: time, (n,), s.
        pose: body pose in the world [x, y, theta], (n, 3), m, m, rad (theta unwrapped).
        height: platform centre height above the plate, (n,), m.
        leg_deflection: tube tip deflections leg0_x, leg0_y, leg1_x, ..., (n, 6), m.
        voltage: commanded channel voltages in the same order, (n, 6), V.
        quat: platform orientation [w, x, y, z], (n, 4).
        contact_force: per foot [normal, tangent1, tangent2] in the contact frame, (n, 3, 3), N,
            or None when not recorded.
        meta: provenance (preset, model hash, timestep, record_every, ...), JSON-serialisable.
    """

    t: np.ndarray
    pose: np.ndarray
    height: np.ndarray
    leg_deflection: np.ndarray
    voltage: np.ndarray
    quat: np.ndarray
    contact_force: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Span of the record, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def window(self, t0: float | None = None, t1: float | None = None) -> Trajectory:
        """The samples with t0 <= t <= t1."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        keep = (self.t >= lo - 1e-15) & (self.t <= hi + 1e-15)
        cf = None if self.contact_force is None else self.contact_force[keep]
        return Trajectory(self.t[keep], self.pose[keep], self.height[keep],
                          self.leg_deflection[keep], self.voltage[keep], self.quat[keep], cf,
                          dict(self.meta))

    def mean_velocity_world(self) -> np.ndarray:
        """Mean velocity over the record in the world frame [vx, vy, omega], (3,)."""
        if self.duration <= 0:
            return np.zeros(3)
        return (self.pose[-1] - self.pose[0]) / self.duration

    def mean_velocity_body(self) -> np.ndarray:
        """Mean velocity in the body frame at the record's mean heading [ux, uy, omega], (3,).

        The displacement is rotated into the body frame of each sample's heading and integrated,
        so a turning body is handled exactly to first order in the sampling interval.
        """
        if self.duration <= 0:
            return np.zeros(3)
        th = 0.5 * (self.pose[1:, 2] + self.pose[:-1, 2])
        return to_body(np.diff(self.pose, axis=0), th).sum(axis=0) / self.duration

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write to ``path`` (.npz) through a temporary file and a rename."""
        arrays = dict(t=self.t, pose=self.pose, height=self.height,
                      leg_deflection=self.leg_deflection, voltage=self.voltage, quat=self.quat)
        if self.contact_force is not None:
            arrays["contact_force"] = self.contact_force
        return SCHEMA.write(path, dict(meta=self.meta), arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory file, checking every field (see ``SCHEMA``).

        Raises:
            UserError: missing, corrupt or foreign file, or a field of the wrong type, shape or
                range, or inconsistent with the others; the message names the field.
        """
        data = SCHEMA.read(path)
        a = data.arrays
        return cls(t=a["t"], pose=a["pose"], height=a["height"],
                   leg_deflection=a["leg_deflection"], voltage=a["voltage"], quat=a["quat"],
                   contact_force=a.get("contact_force"), meta=data.header["meta"])


# Bounds of what a recorded episode can hold (corruption, not physics, beyond them).
# Position on the plate: the scene's glass plate is 0.2 m wide; 1 m is beyond any world.
POSITION_MAX = 1.0
# Unwrapped heading: at most SPIN_MAX for TIME_MAX from a start in (-pi, pi].
HEADING_MAX = SPIN_MAX * TIME_MAX + math.pi
# Platform centre height above the plate: it rests at ~15.5 mm (tube and foot) and the simulation
# refuses 1 mm of lift (physics.sim.MAX_LIFT); no tube-legged robot of this class stands 1 m tall.
HEIGHT_MAX = 1.0
# Tube tip deflection: the stroke at the rated 150 V is ~11 um; 1 mm is ~90 times that.
DEFLECTION_MAX = 1e-3
# Foot contact force: the robot weighs 0.29 N; 100 N would compress a foot by 0.12 mm (normal
# stiffness ~8.4e5 N/m, static compression 0.1 um). The normal component is never negative.
FORCE_MAX = 100.0
# MuJoCo renormalises the free joint's quaternion every step, so a recorded one has unit norm to
# rounding (~1e-15); 1e-6 refuses any damaged value without resting on the rounding.
QUAT_NORM_TOL = 1e-6
# The recorded heading is yaw_from_quat(quat) unwrapped by multiples of 2 pi: equal to rounding,
# ~1e-16 |theta| (|theta| <= HEADING_MAX).
HEADING_TOL = 1e-9
# Sample times are integer step counts times the timestep: the spacing equals
# record_every * timestep to rounding (~1e-16 * t / spacing, < 1e-9 for any t <= TIME_MAX at
# the 2 us timestep), so 1e-6 relative refuses a broken clock only.
SPACING_RTOL = 1e-6

_POINT = Numbers("center", (2,), -POSITION_MAX, POSITION_MAX, "m")
_RADIUS = Num("radius", 0, POSITION_MAX, "m", lo_open=True)
_SPEEDS = (SPEED_MAX, SPEED_MAX, SPIN_MAX)
_POSE = (POSITION_MAX, POSITION_MAX, HEADING_MAX)

# What the package writes into ``meta`` (physics.sim.Recorder, the drive command, the closed-loop
# episodes), each checked where present; the first four are always written. Other keys pass.
META = Section("meta", (
    Text("preset"),
    Text("model_hash"),
    Num("timestep", 0, TIMESTEP_MAX, "s", lo_open=True),
    Num("record_every", 1, None, integer=True),
    Text("kind", choices=("open-loop", "closed-loop"), required=False),
    Num("soft_start", 0, TIME_MAX, "s", required=False),
    Num("control_period", 0, TIME_MAX, "s", lo_open=True, required=False),
    Text("axis", choices=tuple(a.value for a in Axis), required=False),
    Num("direction", integer=True, choices=(-1, 1), required=False),
    Num("frequency", 0, FREQUENCY_MAX, "Hz", required=False),
    Num("amplitude", 0, VOLTAGE_MAX, "V", required=False),
    # the world the renderer draws (render.framing.World.from_meta)
    Section("world", (Section("workspace", (_POINT, _RADIUS), required=False, nullable=True),
                      Records("obstacles", (_POINT, _RADIUS), required=False),
                      Num("robot_radius", 0, POSITION_MAX, "m", lo_open=True, required=False)),
            required=False),
    Numbers("goal", (3,), tuple(-v for v in _POSE), _POSE, ("m", "m", "rad"), required=False),
    Text("controller", required=False),
    Text("scenario", required=False),
    Numbers("u_max", (3,), 0, _SPEEDS, ("m/s", "m/s", "rad/s"), required=False),
    Text("u_max_source", required=False),
    # a team run (closed_loop.team): this robot's index, the team's size, and the run's identity
    # (a hash of its settings and every robot's record, the same in each robot's file)
    Num("robot", 0, None, integer=True, required=False),
    Num("robots", 2, None, integer=True, required=False),
    Text("run", pattern=r"[0-9a-f]{16,64}", describe="a hex run identity", required=False),
))


def _team_member(header: dict, a: dict) -> str | None:
    meta = header["meta"]
    if ("robot" in meta) != ("robots" in meta):
        return ("header fields meta.robot and meta.robots come together (robot k of a team of "
                "n); this file has one of them")
    if "robot" in meta and not meta["robot"] < meta["robots"]:
        return (f"header field meta.robot = {meta['robot']} is not a robot of a team of "
                f"meta.robots = {meta['robots']} (0 to {meta['robots'] - 1})")
    return None


def _unit_quaternions(header: dict, a: dict) -> str | None:
    norm = np.linalg.norm(a["quat"], axis=1)
    i = int(np.argmax(np.abs(norm - 1.0)))
    if abs(norm[i] - 1.0) > QUAT_NORM_TOL:
        return (f"array 'quat' row {i} has norm {norm[i]:.9g}; orientations are unit "
                f"quaternions (norm 1 to {QUAT_NORM_TOL:g})")
    return None


def _heading_from_quat(header: dict, a: dict) -> str | None:
    th = a["pose"][:, 2]
    d = np.abs(np.angle(np.exp(1j * (th - yaw_from_quat(a["quat"])))))
    bad = np.flatnonzero(d > HEADING_TOL + 1e-15 * np.abs(th))
    if bad.size:
        i = int(bad[0])
        return (f"array 'pose' heading {th[i]:.6g} rad at row {i} disagrees with the yaw of "
                f"'quat' there by {d[i]:.3g} rad")
    return None


def _sampling(header: dict, a: dict) -> str | None:
    meta, t = header["meta"], a["t"]
    spacing = meta["timestep"] * meta["record_every"]
    if len(t) > 1:
        dev = np.abs(np.diff(t) / spacing - 1.0)
        i = int(np.argmax(dev))
        if dev[i] > SPACING_RTOL:
            return (f"array 't' steps by {t[i + 1] - t[i]:.6g} s at [{i}]; meta.record_every * "
                    f"meta.timestep = {spacing:.6g} s")
    if "control_period" in meta:
        k = meta["control_period"] / spacing
        if round(k) < 1 or abs(k - round(k)) > SPACING_RTOL * k:
            return (f"header field meta.control_period = {meta['control_period']:.6g} s is not a "
                    f"multiple of meta.record_every * meta.timestep = {spacing:.6g} s")
    return None


def _speeds(header: dict, a: dict) -> str | None:
    t, pose = a["t"], a["pose"]
    if len(t) < 2:
        return None
    dt = np.diff(t)
    speed = np.hypot(*np.diff(pose[:, :2], axis=0).T) / dt
    spin = np.abs(np.diff(pose[:, 2])) / dt
    for name, v, vmax, unit in (("speed", speed, SPEED_MAX, "m/s"),
                                ("rotation rate", spin, SPIN_MAX, "rad/s")):
        i = int(np.argmax(v))
        if v[i] > vmax:
            return (f"array 'pose' implies a body {name} of {v[i]:.3g} {unit} between rows {i} "
                    f"and {i + 1}; at most {vmax:g} {unit} is physical")
    return None


SCHEMA = Schema(
    what="trajectory file", format=FORMAT, version=VERSION, fields=(META,),
    arrays=(
        Array("t", ("n",), 0, TIME_MAX, "s", increasing=True),
        Array("pose", ("n", 3), tuple(-v for v in _POSE), _POSE, ("m", "m", "rad")),
        Array("height", ("n",), 0, HEIGHT_MAX, "m"),
        Array("leg_deflection", ("n", 6), -DEFLECTION_MAX, DEFLECTION_MAX, "m"),
        Array("voltage", ("n", 6), -VOLTAGE_MAX, VOLTAGE_MAX, "V"),
        Array("quat", ("n", 4), -1.0, 1.0),
        Array("contact_force", ("n", 3, 3), (0.0, -FORCE_MAX, -FORCE_MAX), FORCE_MAX, "N",
              required=False),
    ),
    minimum={"n": 1},
    checks=(_unit_quaternions, _heading_from_quat, _sampling, _speeds, _team_member),
)
