"""Steady motion of open-loop drives: run them (batched, C speed) and measure their mean motion.

One measurement is one open-loop run per drive (:func:`stickslip_mj.physics.sim.run_open_loop`):
a soft start that ramps the stepping amplitude and frequency up from zero, a settling time at the
full command, then the averaging window at the end of the run (:class:`Timing`). The window
holds whole cycles of the slowest stepping axis, so that the mean over it carries no part-cycle
bias, and its two halves (again whole cycles) give the measurement's own repeatability. Each
run yields the mean body and world velocities, the step per cycle of its stepping axis and the
largest platform lift (:class:`Measured`). The calibration, the stick-slip laws, the error maps,
the ``stickslip drive`` command and the convergence benchmark all measure through here.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resume import Stored
from stickslip_mj.core.schema import SPEED_MAX, SPIN_MAX, Array
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand, Mode
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import MAX_LIFT, run_open_loop
from stickslip_mj.physics.trajectory import Trajectory

# Runs per batched call: bounds the memory of the recorded states (~15 MB per 110 ms run at the
# default timing). Every run is independent, so the batch size does not change any result.
BATCH = 48


@dataclass(frozen=True)
class Timing:
    """How one steady-motion measurement runs: soft start, settling, then the averaging window.

    The defaults are those the shipped inverse maps were calibrated with (their header records
    them). The soft start raises amplitude and frequency over 30 ms so that the body is not asked
    for more than friction can give; the body, accelerated by friction alone (at most
    mu*g = 1.5 m/s^2, less while the feet slip part of each cycle), then needs time to reach
    its steady speed. The 40 ms settling was chosen on an earlier model, whose 20 ms means after
    the soft start read 21.8, 27.4, 28.1, 28.1 mm/s at 1200 Hz. Measured on the current nominal
    robot: below the rocking regime the speed is steady from the end of the soft start (300 Hz:
    6.74, 6.79, 6.84, 6.77 mm/s), but at 1200 Hz it is still rising through the window (15.96,
    16.70, 20.01, 24.35, then ~27-28 mm/s from 110 ms), so the maps' top-of-band speeds are
    those of this 110 ms run. Changing these defaults means regenerating the shipped maps. The
    40 ms window holds whole cycles of the slowest stepping axis, at least two at the lowest
    calibrated frequency (50 Hz).

    Attributes:
        soft_start: amplitude and frequency ramp, s (>= 0).
        settle: time at the full command before the window, s (>= 0).
        window: averaging window at the end of the run, s (> 0).

    Raises:
        UserError: a value that is not finite, a negative soft start or settling time, or a
            window that is not positive.
    """

    soft_start: float = 0.03
    settle: float = 0.04
    window: float = 0.04

    def __post_init__(self) -> None:
        """Refuse values no run can have."""
        for name, positive in (("soft_start", False), ("settle", False), ("window", True)):
            value = getattr(self, name)
            ok = isinstance(value, int | float) and math.isfinite(value) and (
                value > 0 if positive else value >= 0)
            if not ok:
                raise UserError(f"measurement timing {name} = {value!r} s is not accepted; "
                                f"give a finite value {'> 0' if positive else '>= 0'}")

    @property
    def duration(self) -> float:
        """Total simulated time, s."""
        return self.soft_start + self.settle + self.window


@dataclass(frozen=True)
class Measured:
    """Steady motion of a batch of open-loop drives, one row per drive.

    Attributes:
        velocity: mean body-frame velocity over the window [ux, uy, omega], (n, 3), m/s, m/s,
            rad/s.
        velocity_world: mean world-frame velocity over the window [vx, vy, omega], (n, 3).
        step_per_cycle: mean displacement per cycle along the one stepping axis over the window
            (its velocity over its frequency), (n,), m (rad for theta); NaN where no axis or
            more than one axis steps.
        max_lift: largest platform rise above its resting height during the whole run, (n,), m.
        repeat: |difference| between the two half-windows' mean body velocities, (n, 3): the
            measurement's own repeatability (a steady drive gives equal halves).
    """

    velocity: np.ndarray
    velocity_world: np.ndarray
    step_per_cycle: np.ndarray
    max_lift: np.ndarray
    repeat: np.ndarray

    @classmethod
    def stored(cls, spec: Any) -> Stored:
        """What a kept measurement of ``spec`` (a task with ``drives``) holds (resume.Resumable).

        One row per drive of the task, float64; velocities within the physical bounds of
        ``fields``; the lift from 0 (a maximum over the run minus its first value) to the 1 mm
        the simulation refuses; the half-window spread >= 0. ``step_per_cycle`` is NaN exactly
        where the drive has not one stepping axis, and elsewhere the velocity along that axis
        over its frequency (the division measure does, so equal to rounding: 1e-12 relative).
        """
        drives = [dict(d) for d in spec.drives]
        n = len(drives)
        vel, units = (SPEED_MAX, SPEED_MAX, SPIN_MAX), ("m/s", "m/s", "rad/s")
        low = tuple(-v for v in vel)

        def steps(fields: dict, a: dict) -> str | None:
            for i, cmds in enumerate(drives):
                stepping = _stepping(cmds)
                got = a["step_per_cycle"][i]
                if len(stepping) != 1:
                    if not np.isnan(got):
                        return (f"array 'step_per_cycle' [{i}] = {got:.6g}, but drive {i} has "
                                f"{len(stepping)} stepping axes (NaN expected)")
                    continue
                axis, c = stepping[0]
                want = a["velocity"][i, AXIS_ORDER.index(axis)] / c.frequency
                if not abs(got - want) <= 1e-12 * abs(want):
                    return (f"array 'step_per_cycle' [{i}] = {got:.6g} is not velocity "
                            f"{axis.value} / {c.frequency:g} Hz = {want:.6g}")
            return None

        return Stored(arrays=(
            Array("velocity", (n, 3), low, vel, units, dtype="float64"),
            Array("velocity_world", (n, 3), low, vel, units, dtype="float64"),
            Array("step_per_cycle", (n,), -1.0, 1.0, "m", nan_ok=True, dtype="float64"),
            Array("max_lift", (n,), 0.0, MAX_LIFT, "m", dtype="float64"),
            Array("repeat", (n, 3), 0.0, tuple(2 * v for v in vel), units, dtype="float64"),
        ), checks=(steps,))


def _stepping(commands: Mapping[Axis, AxisCommand]) -> list[tuple[Axis, AxisCommand]]:
    """The axes that step (sawtooth of positive frequency and amplitude)."""
    return [(a, c) for a, c in commands.items()
            if c.mode is Mode.STEPPING and c.frequency > 0 and c.amplitude > 0]


def averaging_window(commands: Mapping[Axis, AxisCommand], timing: Timing
                     ) -> tuple[float, float]:
    """Start and mid-point of the averaging window of one drive, s from the run's start.

    The window ends with the run and holds the largest whole number of cycles of the slowest
    stepping axis that fits in ``timing.window``; its mid-point splits those cycles in two
    (the first half gets the extra one when the count is odd). With no stepping axis, or fewer
    than two whole cycles, the window is ``timing.window`` itself, split at its middle.

    Args:
        commands: the drive's axis commands.
        timing: the measurement timing.

    Returns:
        (start, mid), s.
    """
    end = timing.duration
    freqs = [c.frequency for _, c in _stepping(commands)]
    if not freqs:
        return end - timing.window, end - timing.window / 2
    f = min(freqs)
    ncyc = math.floor(f * timing.window + 1e-9)
    if ncyc < 2:
        return end - timing.window, end - timing.window / 2
    return end - ncyc / f, end - (ncyc // 2) / f


def steady_motion(commands: Sequence[Mapping[Axis, AxisCommand]],
                  trajectories: Sequence[Trajectory], timing: Timing) -> Measured:
    """Measure recorded open-loop runs (one per drive, each run under ``timing``).

    Args:
        commands: axis commands per run, (n,).
        trajectories: the runs, recorded from their start, (n,).
        timing: the timing they ran under.

    Returns:
        Their steady motion, one row per run.
    """
    n = len(commands)
    vel, vw, rep = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    step, lift = np.empty(n), np.empty(n)
    for i, (cmds, tr) in enumerate(zip(commands, trajectories, strict=True)):
        t0, tm = averaging_window(cmds, timing)
        w = tr.window(t0, None)
        vel[i] = w.mean_velocity_body()
        vw[i] = w.mean_velocity_world()
        rep[i] = np.abs(tr.window(t0, tm).mean_velocity_body()
                        - tr.window(tm, None).mean_velocity_body())
        stepping = _stepping(cmds)
        if len(stepping) == 1:
            axis, c = stepping[0]
            step[i] = vel[i, AXIS_ORDER.index(axis)] / c.frequency
        else:
            step[i] = np.nan
        lift[i] = np.max(tr.height) - tr.height[0]
    return Measured(vel, vw, step, lift, rep)


def measure(models: BuiltModel | Sequence[BuiltModel],
            commands: Sequence[Mapping[Axis, AxisCommand]], *, timing: Timing = Timing(),
            nthread: int = 0, progress: Callable[[float], None] | None = None) -> Measured:
    """Run each drive (one simulation each, batched in C) and measure its steady motion.

    Args:
        models: one model for all drives, or one per drive.
        commands: axis commands per drive, (n,) (a dict per drive, or any mapping such as
            :class:`stickslip_mj.maps.locomotion.DriveSetting`).
        timing: soft start, settling and window.
        nthread: worker threads (0: all cores).
        progress: called with the share done.

    Returns:
        The drives' steady motion, one row per drive.

    Raises:
        SimulationError: see :meth:`stickslip_mj.physics.sim.Runner.step`.
    """
    nthread = nthread or (os.cpu_count() or 1)
    commands = list(commands)
    n = len(commands)
    per_model = not isinstance(models, BuiltModel)
    parts = []
    for lo in range(0, n, BATCH):
        hi = min(n, lo + BATCH)
        sub = list(models)[lo:hi] if per_model else models

        def part(share: float, lo: int = lo, hi: int = hi) -> None:
            if progress is not None:
                progress((lo + share * (hi - lo)) / n)

        trajs = run_open_loop(sub, commands[lo:hi], timing.duration,
                              soft_start=timing.soft_start, nthread=nthread, progress=part)
        parts.append(steady_motion(commands[lo:hi], trajs, timing))
    if not parts:
        return Measured(np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0),
                        np.empty((0, 3)))
    return Measured(*(np.concatenate([getattr(p, f.name) for p in parts])
                      for f in dataclasses.fields(Measured)))
