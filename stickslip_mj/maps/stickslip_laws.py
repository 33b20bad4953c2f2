"""Measurements of the stick-slip laws on the physics model.

Step per cycle, frequency and amplitude sweeps, back-slip, cross-axis error, standstill drift.

Each function runs open-loop episodes (batched, C speed) and returns a frozen result; the
benchmark ``benchmarks/stickslip_laws.py`` prints them as tables and the tests check them on
short runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import Runner, run_open_loop
from stickslip_mj.physics.trajectory import Trajectory

# Default timing of a step measurement: the soft start raises amplitude and frequency over 30 ms;
# the body, accelerated by friction alone (at most mu*g = 1.5 m/s^2, less while the feet slip
# part of each cycle), reaches its steady speed about 30 ms later (measured: at 1200 Hz the
# 20 ms means after the soft start read 21.8, 27.4, 28.1, 28.1 mm/s); the mean is taken over
# the window after that settling time.
SOFT_START = 0.03
SETTLE = 0.03
WINDOW = 0.03


@dataclass(frozen=True)
class DriveSetting:
    """One open-loop drive: axis commands, by axis (stepping or scanning)."""

    commands: tuple[tuple[Axis, AxisCommand], ...]

    @staticmethod
    def single(axis: Axis, frequency: float, amplitude: float, direction: int = 1
               ) -> DriveSetting:
        """One axis stepping."""
        return DriveSetting(((axis, AxisCommand.stepping(frequency, amplitude, direction)),))

    def as_dict(self) -> dict[Axis, AxisCommand]:
        """The commands as the dict the drive takes."""
        return dict(self.commands)


@dataclass(frozen=True)
class StepResult:
    """Mean motion of one open-loop drive over the measurement window.

    Attributes:
        setting: the drive.
        velocity_body: mean body-frame velocity [ux, uy, omega], m/s, m/s, rad/s.
        velocity_world: mean world-frame velocity [vx, vy, omega].
        step_per_cycle: mean displacement per cycle of the first axis's frequency along that
            axis (m, or rad for theta); NaN when it does not step.
        max_lift: largest platform rise above its resting height during the run, m.
    """

    setting: DriveSetting
    velocity_body: np.ndarray
    velocity_world: np.ndarray
    step_per_cycle: float
    max_lift: float


def measure(models: BuiltModel | Sequence[BuiltModel], settings: Sequence[DriveSetting], *,
            soft_start: float = SOFT_START, settle: float = SETTLE, window: float = WINDOW,
            nthread: int = 1, record_every: int = 5) -> list[StepResult]:
    """Run each drive setting (one simulation each, batched) and measure its mean motion.

    Each run is a soft start, a settling time and the measurement window (all in s).
    """
    trajs = run_open_loop(models, [s.as_dict() for s in settings], soft_start + settle + window,
                          soft_start=soft_start, nthread=nthread, record_every=record_every)
    return [step_result(s, tr, soft_start + settle)
            for s, tr in zip(settings, trajs, strict=True)]


def step_result(setting: DriveSetting, traj: Trajectory, t0: float) -> StepResult:
    """The StepResult of a recorded run, averaged from ``t0`` to the end."""
    w = traj.window(t0, None)
    vb = w.mean_velocity_body()
    axis, cmd = setting.commands[0]
    k = AXIS_ORDER.index(axis)
    step = vb[k] / cmd.frequency if cmd.frequency > 0 else float("nan")
    lift = float(np.max(traj.height) - traj.height[0])
    return StepResult(setting, vb, w.mean_velocity_world(), float(step), lift)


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
                    amplitude: float, *, nthread: int = 1, **kw) -> FrequencySweep:
    """Measure the velocity along ``axis`` at each frequency and fit a line through them."""
    res = measure(model, [DriveSetting.single(axis, f, amplitude) for f in frequencies],
                  nthread=nthread, **kw)
    k = AXIS_ORDER.index(axis)
    f = np.asarray(frequencies, float)
    v = np.array([r.velocity_body[k] for r in res])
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
                    frequency: float, *, nthread: int = 1, **kw) -> AmplitudeSweep:
    """Measure the step per cycle at each amplitude (the last is taken as full amplitude)."""
    res = measure(model, [DriveSetting.single(axis, frequency, a) for a in amplitudes],
                  nthread=nthread, **kw)
    a = np.asarray(amplitudes, float)
    step = np.array([r.step_per_cycle for r in res])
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
    n = r.total_mass * 9.81 / 3
    gain = r.tube.actuator_gain * min(p.imperfections.gain_scale)
    mu = r.friction * max(p.imperfections.friction_scale)
    return mu * n / (2 * gain)


@dataclass(frozen=True)
class BackSlip:
    """Backward motion of the body along the driven axis during the flybacks."""

    per_cycle: np.ndarray  # largest backward excursion within each cycle, m (or rad)
    step: float  # mean net step per cycle, m (or rad)


def back_slip(traj: Trajectory, axis: Axis, frequency: float, t0: float = SOFT_START
              ) -> BackSlip:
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
    a, b, both = (r.velocity_body for r in measure(model, settings, nthread=nthread))
    scale = np.array([1.0, 1.0, model.preset.robot.leg_radius])
    expect = a + b
    return float(np.linalg.norm((both - expect) * scale) / np.linalg.norm(expect * scale))
