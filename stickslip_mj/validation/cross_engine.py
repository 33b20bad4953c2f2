"""Drive points measured on MuJoCo, on Drake and on the exact Coulomb reference, side by side.

Both engines run the same open-loop drive (the project's soft start, settling and averaging
window, :class:`stickslip_mj.maps.measure.Timing`) and are measured by the same code
(:func:`stickslip_mj.maps.measure.steady_motion`): the step per cycle is the mean body velocity
along the driven axis over the window's whole cycles divided by the frequency, and the
platform lift the largest rise of the platform centre above its rest during the run. Added here:
the feet's clearance above the plate (foot centre height minus the ball radius, from the pose,
the tube deflections and the rest geometry; negative while the ball presses into the plate),
its largest value over the window (``foot_lift``), and the share of the window's cycles in which
some foot leaves the plate.

The project has no numeric rule for its rocking regime ("a foot's normal force drops to zero for
part of most cycles, and the platform rises up to about 1 um", docs/physics.md). Leaving the plate
alone is not it: at 150 V a foot unloads for a moment at every flyback from 50 Hz on (10-140 nm of
clearance on both engines). The rule here: the platform **rocks** when, in the steady window, a
foot rises off the plate by more than the contact's static compression W / k_n (0.116 um on the
nominal robot), i.e. the foot's flight exceeds the elastic scale of the contact that carries it.
The rocking **onset** at a fixed amplitude is the lowest frequency of a grid at which it rocks;
``sustained_onset`` the lowest from which every higher grid point rocks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stickslip_mj.maps.measure import Measured, Timing, averaging_window, steady_motion
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.params import Preset
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.validation import reference
from stickslip_mj.validation.contrast import MapContrast, map_contrast  # noqa: F401 (re-export)
from stickslip_mj.validation.drake_model import DrakeRobot, foot_frames

TIMING = Timing()  # the project's measurement timing (maps/measure.py)


@dataclass(frozen=True)
class DrivePoint:
    """One single-axis drive: the sawtooth of ``axis`` at ``frequency`` Hz and ``amplitude`` V."""

    axis: Axis
    frequency: float
    amplitude: float

    def commands(self) -> dict[Axis, AxisCommand]:
        """The axis commands of this drive (+ direction)."""
        return {self.axis: AxisCommand.stepping(self.frequency, self.amplitude, 1)}

    @property
    def label(self) -> str:
        """E.g. ``x 350 Hz 90 V``."""
        return f"{self.axis.value} {self.frequency:g} Hz {self.amplitude:g} V"


@dataclass(frozen=True)
class PointResult:
    """One drive point measured on one engine.

    Attributes:
        point: the drive.
        engine: ``mujoco`` or ``drake``.
        step_per_cycle: mean step per cycle along the axis over the window, m (rad for theta).
        platform_lift: largest rise of the platform centre above its rest during the run, m
            (``Measured.max_lift``).
        foot_lift: largest clearance of any foot above the plate over the window, m (negative:
            every foot stayed pressed in; then its size is the smallest penetration).
        lift_share: share of the window's whole cycles in which some foot left the plate.
        threshold: the rocking threshold, the contact's static compression W / k_n, m.
        cross: mean body velocity across the axis over the window, (3,), m/s, m/s, rad/s, with
            the driven axis's entry zeroed.
    """

    point: DrivePoint
    engine: str
    step_per_cycle: float
    platform_lift: float
    foot_lift: float
    lift_share: float
    cross: tuple[float, float, float]
    threshold: float

    @property
    def rocks(self) -> bool:
        """A foot rises off the plate by more than the static compression in the window."""
        return self.foot_lift > self.threshold


def rest_compression(preset: Preset) -> float:
    """A foot's static compression W / k_n, m: the rocking threshold."""
    return preset.robot.foot_load / preset.robot.normal_stiffness


def foot_clearance(tr: Trajectory, preset: Preset) -> np.ndarray:
    """Each foot's clearance above the plate, (n, 3), m: foot centre height minus its radius.

    The foot centre is the platform pose applied to the foot's rest offset plus its two tube
    deflections along their slide axes (:func:`stickslip_mj.validation.drake_model.foot_frames`),
    the geometry of both engines' models.
    """
    offsets, axes = foot_frames(preset)
    w, x, y, z = (tr.quat[:, i] for i in range(4))
    row = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
    out = np.empty((len(tr.t), 3))
    for i in range(3):
        local = (offsets[i][None] + tr.leg_deflection[:, 2 * i, None] * axes[2 * i]
                 + tr.leg_deflection[:, 2 * i + 1, None] * axes[2 * i + 1])
        out[:, i] = tr.height + np.einsum("nj,nj->n", row, local) - preset.robot.foot_radius
    return out


def lift_of(tr: Trajectory, preset: Preset, point: DrivePoint, timing: Timing
            ) -> tuple[float, float]:
    """(largest foot clearance over the window, share of the window's cycles with a foot off)."""
    t0, _ = averaging_window(point.commands(), timing)
    keep = tr.t >= t0 - 1e-15
    clear = foot_clearance(tr, preset)[keep].max(axis=1)
    t = tr.t[keep]
    cycle = np.minimum(np.floor((t - t0) * point.frequency + 1e-9).astype(int),
                       max(0, math.floor(point.frequency * (timing.duration - t0) + 1e-9) - 1))
    ncyc = int(cycle.max()) + 1
    off = np.zeros(ncyc, bool)
    np.logical_or.at(off, cycle, clear > 0.0)
    return float(clear.max()), float(off.mean())


def results(engine: str, points: Sequence[DrivePoint], trajectories: Sequence[Trajectory],
            preset: Preset, timing: Timing) -> list[PointResult]:
    """Measure recorded runs of ``points`` (one each, run under ``timing``) on one engine."""
    cmds = [p.commands() for p in points]
    m = steady_motion(cmds, trajectories, timing)
    out = []
    for i, (p, tr) in enumerate(zip(points, trajectories, strict=True)):
        foot, share = lift_of(tr, preset, p, timing)
        cross = m.velocity[i].copy()
        cross[[Axis.X, Axis.Y, Axis.THETA].index(p.axis)] = 0.0
        out.append(PointResult(p, engine, float(m.step_per_cycle[i]), float(m.max_lift[i]),
                               foot, share, tuple(float(c) for c in cross),
                               rest_compression(preset)))
    return out


def run_mujoco(built: BuiltModel, points: Sequence[DrivePoint], timing: Timing = TIMING, *,
               nthread: int = 2) -> list[Trajectory]:
    """The MuJoCo runs of ``points`` (batched), as ``maps.measure.measure`` runs them."""
    return run_open_loop(built, [p.commands() for p in points], timing.duration,
                         soft_start=timing.soft_start, nthread=nthread)


def run_drake(robot: DrakeRobot, points: Sequence[DrivePoint], timing: Timing = TIMING
              ) -> list[Trajectory]:
    """The Drake runs of ``points``, one after the other."""
    return [robot.simulate(p.commands(), timing.duration, soft_start=timing.soft_start)
            for p in points]


def measure_mujoco(built: BuiltModel, points: Sequence[DrivePoint], timing: Timing = TIMING,
                   *, nthread: int = 2) -> list[PointResult]:
    """Drive points on MuJoCo."""
    return results("mujoco", points, run_mujoco(built, points, timing, nthread=nthread),
                   built.preset, timing)


def measure_drake(robot: DrakeRobot, points: Sequence[DrivePoint], timing: Timing = TIMING
                  ) -> list[PointResult]:
    """Drive points on Drake."""
    return results("drake", points, run_drake(robot, points, timing), robot.preset, timing)


def reference_step(preset: Preset, point: DrivePoint) -> float:
    """The exact Coulomb reference's step per cycle, m; NaN for theta (it reduces x and y only)."""
    if point.axis is Axis.THETA:
        return float("nan")
    return reference.step_per_cycle(preset, point.axis.value, point.frequency, point.amplitude)


def drake_measurer(robot: DrakeRobot) -> Callable[..., Measured]:
    """A measurer with :func:`stickslip_mj.maps.measure.measure`'s arguments that runs Drake.

    For :func:`stickslip_mj.maps.errormap.measure_requests`: the model argument is ignored (the
    Drake robot was built from its preset), the drives run one after the other.
    """

    def measurer(_built, commands: Sequence[Mapping[Axis, AxisCommand]], *,
                 timing: Timing = TIMING, nthread: int = 0,
                 progress: Callable[[float], None] | None = None) -> Measured:
        trajs = []
        for i, c in enumerate(commands):
            trajs.append(robot.simulate(dict(c), timing.duration, soft_start=timing.soft_start))
            if progress is not None:
                progress((i + 1) / len(commands))
        return steady_motion(list(commands), trajs, timing)

    return measurer


def onset(results: Sequence[PointResult]) -> tuple[float, float]:
    """(first, sustained) rocking onset over a frequency grid at one amplitude, Hz.

    ``first``: the lowest frequency that rocks; ``sustained``: the lowest from which every higher
    one rocks. NaN where none does.
    """
    rs = sorted(results, key=lambda r: r.point.frequency)
    rocks = [r.rocks for r in rs]
    first = next((r.point.frequency for r in rs if r.rocks), float("nan"))
    sustained = float("nan")
    for i in range(len(rs) - 1, -1, -1):
        if not rocks[i]:
            break
        sustained = rs[i].point.frequency
    return first, sustained


@dataclass(frozen=True)
class Comparison:
    """Drive points on both engines and the exact reference.

    Attributes:
        mujoco: MuJoCo's results, one per point.
        drake: Drake's, in the same order.
        reference: the exact Coulomb reference's step per cycle, m (NaN for theta).
    """

    mujoco: tuple[PointResult, ...]
    drake: tuple[PointResult, ...]
    reference: tuple[float, ...]

    @property
    def points(self) -> tuple[DrivePoint, ...]:
        """The drive points."""
        return tuple(r.point for r in self.mujoco)

    def difference(self) -> np.ndarray:
        """Drake's step against MuJoCo's, relative, (n,)."""
        return np.array([d.step_per_cycle / m.step_per_cycle - 1.0
                         for m, d in zip(self.mujoco, self.drake, strict=True)])


def compare(built: BuiltModel, robot: DrakeRobot, points: Sequence[DrivePoint],
            timing: Timing = TIMING, *, nthread: int = 2, with_reference: bool = True
            ) -> Comparison:
    """Measure ``points`` on MuJoCo (``built``), Drake (``robot``) and the reference."""
    mj = measure_mujoco(built, points, timing, nthread=nthread)
    dr = measure_drake(robot, points, timing)
    ref = [reference_step(built.preset, p) if with_reference else float("nan") for p in points]
    return Comparison(tuple(mj), tuple(dr), tuple(ref))
