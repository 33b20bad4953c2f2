"""Measurements of the stick-slip laws on the physics model.

Step per cycle, frequency and amplitude sweeps, back-slip, cross-axis error, standstill drift.

Each function runs open-loop episodes (batched, C speed, through
:func:`stickslip_mj.maps.measure.measure` and its timing) and returns a frozen result; the
benchmark ``benchmarks/locomotion.py`` prints them as tables and the tests check them on
short runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import Runner
from stickslip_mj.physics.trajectory import Trajectory


@dataclass(frozen=True)
class DriveSetting(Mapping[Axis, AxisCommand]):
    """One open-loop drive: axis commands, by axis (stepping or scanning).

    A read-only, hashable mapping axis -> command, so it is what
    :func:`stickslip_mj.maps.measure.measure` and the drive take.
    """

    commands: tuple[tuple[Axis, AxisCommand], ...]

    def __getitem__(self, axis: Axis) -> AxisCommand:
        """The command of ``axis``."""
        return dict(self.commands)[axis]

    def __iter__(self) -> Iterator[Axis]:
        """The axes, in the order given."""
        return iter([a for a, _ in self.commands])

    def __len__(self) -> int:
        """Number of commanded axes."""
        return len(self.commands)

    @staticmethod
    def single(axis: Axis, frequency: float, amplitude: float, direction: int = 1
               ) -> DriveSetting:
        """One axis stepping."""
        return DriveSetting(((axis, AxisCommand.stepping(frequency, amplitude, direction)),))

    def as_dict(self) -> dict[Axis, AxisCommand]:
        """The commands as the dict the drive takes."""
        return dict(self.commands)


@dataclass(frozen=True)
class LinearFit:
    """Least-squares line y = slope * x + intercept with its coefficient of determination."""

    slope: float
    intercept: float
    r2: float

    @staticmethod
    def of(x: np.ndarray, y: np.ndarray) -> LinearFit:
        """Fit a line to (x, y)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        a, b = np.polyfit(x, y, 1)
        resid = y - (a * x + b)
        ss = float(np.sum((y - y.mean()) ** 2))
        r2 = 1.0 - float(np.sum(resid**2)) / ss if ss > 0 else 1.0
        return LinearFit(float(a), float(b), r2)


@dataclass(frozen=True)
class FrequencySweep:
    """Velocity along an axis against drive frequency at fixed amplitude."""

    axis: Axis
    amplitude: float
    frequency: np.ndarray
    velocity: np.ndarray
    step: np.ndarray
    fit: LinearFit


def frequency_sweep(model: BuiltModel, axis: Axis, frequencies: Sequence[float],
                    amplitude: float, *, nthread: int = 1, timing: Timing | None = None
                    ) -> FrequencySweep:
    """Measure the velocity along ``axis`` at each frequency and fit a line through them.

    ``timing`` is the measurement's (default :class:`stickslip_mj.maps.measure.Timing`'s).
    """
    res = measure(model, [DriveSetting.single(axis, f, amplitude) for f in frequencies],
                  timing=timing or Timing(), nthread=nthread)
    k = AXIS_ORDER.index(axis)
    f = np.asarray(frequencies, float)
    v = res.velocity[:, k]
    return FrequencySweep(axis, amplitude, f, v, v / f, LinearFit.of(f, v))


@dataclass(frozen=True)
class AmplitudeSweep:
    """Step per cycle against amplitude at fixed frequency, with the zero-step threshold."""

    axis: Axis
    frequency: float
    amplitude: np.ndarray
    step: np.ndarray
    threshold: float  # largest amplitude whose step is below 2% of the full-amplitude step, V


def amplitude_sweep(model: BuiltModel, axis: Axis, amplitudes: Sequence[float],
                    frequency: float, *, nthread: int = 1, timing: Timing | None = None,
                    measurer: Callable[..., Measured] = measure) -> AmplitudeSweep:
    """Measure the step per cycle at each amplitude (the largest is taken as full amplitude).

    ``timing`` is the measurement's (default :class:`stickslip_mj.maps.measure.Timing`'s);
    ``measurer`` another engine's stand-in for :func:`stickslip_mj.maps.measure.measure`
    (``validation.cross_engine.drake_measurer``).
    """
    res = measurer(model, [DriveSetting.single(axis, frequency, a) for a in amplitudes],
                   timing=timing or Timing(), nthread=nthread)
    a = np.asarray(amplitudes, float)
    step = res.step_per_cycle
    full = step[np.argmax(a)]
    below = a[np.abs(step) < 0.02 * abs(full)]
    return AmplitudeSweep(axis, frequency, a, step, float(below.max()) if below.size else 0.0)


def flyback_threshold(model: BuiltModel) -> float:
    """Closed-form peak amplitude below which a flyback cannot break static friction, V.

    A flyback of swing 2A, fast against the body mode, changes a leg's tube force by k*g*2A
    while the platform has not yet moved; the foot slips only if that exceeds its friction
    limit mu*N with N = m*g/3. So A* = mu*m*g / (6*k*g_v) (k*g_v: the actuator gain, N/V). The
    amplifier filter and the tube damping soften the force edge, so the measured threshold lies
    above this bound.
    """
    p = model.preset
    r = p.robot
    n = r.foot_load  # m g / 3, with the gravity the model declares (params.GRAVITY)
    gain = r.tube.actuator_gain * min(p.imperfections.gain_scale)
    mu = r.friction * max(p.imperfections.friction_scale)
    return mu * n / (2 * gain)


@dataclass(frozen=True)
class BackSlip:
    """Backward motion of the body along the driven axis during the flybacks."""

    per_cycle: np.ndarray  # largest backward excursion within each cycle, m (or rad)
    step: float  # mean net step per cycle, m (or rad)


def back_slip(traj: Trajectory, axis: Axis, frequency: float, t0: float) -> BackSlip:
    """Largest backward excursion along ``axis`` within each complete drive cycle after ``t0``.

    Positions are taken in the body frame at ``t0``; a positive value is motion against the
    drive direction.
    """
    w = traj.window(t0, None)
    k = AXIS_ORDER.index(axis)
    if k < 2:
        th0 = w.pose[0, 2]
        c, s = np.cos(th0), np.sin(th0)
        rot = np.array([[c, s], [-s, c]])
        pos = (w.pose[:, :2] - w.pose[0, :2]) @ rot.T
        x = pos[:, k]
    else:
        x = w.pose[:, 2] - w.pose[0, 2]
    phase = (w.t - w.t[0]) * frequency
    ncyc = int(np.floor(phase[-1] + 1e-9))  # complete cycles in the window
    cycle = np.floor(phase + 1e-9).astype(int)
    drops = []
    for c_ in range(ncyc):
        seg = x[cycle == c_]
        running_max = np.maximum.accumulate(seg)
        drops.append(float(np.max(running_max - seg)))
    end = np.searchsorted(phase, ncyc - 1e-9)
    step = float((x[min(end, len(x) - 1)] - x[0]) / ncyc) if ncyc else float("nan")
    return BackSlip(np.array(drops), step)


@dataclass(frozen=True)
class Drift:
    """Creep of the platform at standstill with the tubes held deflected."""

    duration: float
    displacement: float  # |xy displacement| over the hold, m
    rotation: float  # |heading change| over the hold, rad


def standstill_drift(model: BuiltModel, volts: Sequence[float], *, duration: float = 1.0,
                     ramp: float = 0.1, nthread: int = 1) -> Drift:
    """Ramp the channels slowly to ``volts`` (6,), settle, then hold and measure the creep.

    The ramp (``ramp`` s; the default spans 22 periods of the body-on-legs mode, so it leaves
    that lightly damped mode nearly at rest) and a settling time of the same length come first;
    the drift is measured over the following ``duration`` s.
    """
    runner = Runner(model, nthread=nthread, record_every=50)
    runner.reset()
    dt = runner.dt
    v = np.asarray(volts, float)
    nr = int(round(ramp / dt)) // 50 * 50
    share = np.arange(1, nr + 1)[:, None] / nr
    runner.step(share * v)
    runner.step(np.tile(v, (nr, 1)))
    average = 10.0 / model.preset.robot.body_resonance_hz  # ten periods of the body mode
    chunk = int(round(average / dt)) // 50 * 50
    hold = np.tile(v, (chunk, 1))
    nchunks = max(2, int(round(duration / (chunk * dt))))
    # The platform rings on its legs (221 Hz, Q ~ 1600 with the ceramic's own loss): compare
    # the mean poses of the first and the last such windows of the hold, not two instants, so
    # the ringing does not read as drift.
    first = runner.poses(runner.step(hold).qpos[0]).mean(axis=0)
    for _ in range(nchunks - 2):
        runner.step(hold)
    last = runner.poses(runner.step(hold).qpos[0]).mean(axis=0)
    return Drift((nchunks - 1) * chunk * dt, float(np.hypot(*(last[:2] - first[:2]))),
                 float(abs(last[2] - first[2])))


def superposition_error(model: BuiltModel, first: tuple[Axis, AxisCommand],
                        second: tuple[Axis, AxisCommand], *, nthread: int = 1) -> float:
    """Relative error of a mixed drive against the sum of its two single-axis motions.

    The norm weighs theta by the leg radius (foot arc length), so that the axes compare.
    """
    settings = [DriveSetting((first,)), DriveSetting((second,)), DriveSetting((first, second))]
    a, b, both = measure(model, settings, nthread=nthread).velocity
    scale = np.array([1.0, 1.0, model.preset.robot.leg_radius])
    expect = a + b
    return float(np.linalg.norm((both - expect) * scale) / np.linalg.norm(expect * scale))
