"""Sawtooth drive signals: per-axis stepping and scanning waveforms, superposed onto six channels.

Each favoured body axis (x, y, theta) has its own waveform generator. In
**stepping** (coarse) mode it is a sawtooth of peak amplitude A: a slow ramp across [-A, +A] and
a fast flyback whose duration is the swing 2A divided by the amplifier's slew rate, stretched to
one period of the tube's first bending mode when that is longer (a shaped flyback,
:func:`flyback_time`), and never a fixed fraction of the period. In **scanning** (fine) mode
the axis level moves at a commanded rate within the stroke and never flies back. The phase is
continuous when frequency or amplitude change between chunks, and the level is continuous when
the mode changes.

An axis waveform reaches the legs through a fixed weight per channel (:func:`axis_weights`). The
three tubes are identical parts mounted symmetrically, so each has a radial and a tangential
electrode pair: body x and body y drive every leg through both pairs, with the cosine and sine of
the leg's angle, and theta drives every leg's tangential pair alone. A mixed request superposes
the axes' waveforms on every electrode, each at its own frequency, and the sum is clipped to the
rated voltage: the rule a real multi-channel drive uses. Stepping commands marked ``sync`` share
one sawtooth instead (one frequency, phase and flyback on every channel; the ``vector`` strategy
of :mod:`stickslip_mj.maps.strategies`).

Sign convention: the foot sticks during the slow ramp, so the body moves opposite to the tube
tip. The ``+`` direction of an axis is the one that moves the body along +axis: its ramp falls
(tips move towards -axis) and its flyback rises.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.hardware import Amplifier, Robot


class Axis(enum.Enum):
    """A favoured direction of the body frame."""

    X = "x"
    Y = "y"
    THETA = "theta"


AXIS_ORDER = (Axis.X, Axis.Y, Axis.THETA)


class Mode(enum.Enum):
    """How an axis waveform moves the tubes."""

    STEPPING = "stepping"
    SCANNING = "scanning"


@dataclass(frozen=True)
class AxisCommand:
    """What one axis's waveform should do until the next command.

    Attributes:
        mode: stepping (sawtooth) or scanning (no flyback).
        frequency: sawtooth frequency, Hz (stepping).
        amplitude: sawtooth peak voltage A, V, 0 <= A <= rated (stepping).
        direction: +1 moves the body along +axis, -1 along -axis (stepping).
        rate: level rate in scanning mode, V/s; positive moves the body along +axis.
        recenter: scanning only: when the level reaches the end of the stroke, fly back to the
            other end at the slew rate (one step) and go on scanning, instead of holding there.
            A closed loop sets it, so that a long slow request never stalls at the rail.
        sync: stepping only: step in phase with every other synced axis of the same drive (one
            common frequency, phase, ramp and flyback, see :meth:`Drive.generate`), so that the
            channels fly back together, once per cycle (the ``vector`` strategy).
    """

    mode: Mode = Mode.STEPPING
    frequency: float = 0.0
    amplitude: float = 0.0
    direction: int = 1
    rate: float = 0.0
    recenter: bool = False
    sync: bool = False

    @staticmethod
    def stepping(frequency: float, amplitude: float, direction: int = 1, *,
                 sync: bool = False) -> AxisCommand:
        """A sawtooth command (``sync``: in phase with the drive's other synced axes)."""
        return AxisCommand(Mode.STEPPING, float(frequency), float(amplitude), int(direction),
                           sync=bool(sync))

    @staticmethod
    def scanning(rate: float, *, recenter: bool = False) -> AxisCommand:
        """A scanning command: the level moves at ``rate`` V/s within the stroke."""
        return AxisCommand(Mode.SCANNING, rate=float(rate), recenter=recenter)


IDLE = AxisCommand()


def axis_weights(robot: Robot) -> np.ndarray:
    """Channel weights of each axis, (3 axes, 6 channels: leg0_radial, leg0_tangential, ...).

    A leg at angle a about the platform centre has radial axis (cos a, sin a) and tangential axis
    (-sin a, cos a). Body x is (cos a, -sin a) in those axes, body y (sin a, cos a), and a
    rotation about the centre moves every foot along its tangent: (0, 1).
    """
    w = np.zeros((3, 6))
    for i, a in enumerate(robot.leg_angles):
        w[0, 2 * i:2 * i + 2] = (math.cos(a), -math.sin(a))
        w[1, 2 * i:2 * i + 2] = (math.sin(a), math.cos(a))
        w[2, 2 * i:2 * i + 2] = (0.0, 1.0)
    return w


def validate_stepping(frequency: float, amplitude: float, *, rated_voltage: float,
                      amplifier: Amplifier) -> None:
    """Check one sawtooth setting.

    Raises:
        UserError: NaN or negative frequency, amplitude outside [0, rated], or a flyback that
            would take more than the amplifier allows of the period.
    """
    if not math.isfinite(frequency) or frequency < 0:
        raise UserError(f"frequency {frequency!r} Hz is not accepted; give a finite value >= 0")
    if not math.isfinite(amplitude) or amplitude < 0 or amplitude > rated_voltage:
        raise UserError(f"amplitude {amplitude!r} V is outside the tube's rated range "
                        f"0..{rated_voltage:g} V")
    share = flyback_time(amplitude, amplifier) * frequency
    if share > amplifier.max_flyback_fraction:
        fmax = amplifier.max_flyback_fraction / flyback_time(amplitude, amplifier)
        raise UserError(f"frequency {frequency:g} Hz is too high for {amplitude:g} V: the "
                        f"flyback would take {share:.0%} of the period; at this amplitude "
                        f"use at most {fmax:.0f} Hz")


def flyback_time(amplitude: float, amplifier: Amplifier) -> float:
    """Flyback duration of a sawtooth of peak ``amplitude``, s.

    The swing over the slew rate, stretched to the amplifier's shaped minimum
    (``Amplifier.min_flyback``: one period of the tube's bending mode) when it is faster.
    """
    return max(2.0 * amplitude / amplifier.slew_rate, amplifier.min_flyback)


@dataclass
class _AxisState:
    phase: float = 0.0  # cycles, in [0, 1)
    level: float = 0.0  # V, the axis value before weighting (signed as the ramp moves)
    stepping: bool = False  # whether the last chunk was a sawtooth
    ramp: float = 1.0  # ramp share of the period of the last sawtooth chunk
    target: float | None = None  # level a re-centring flyback is heading for


class Drive:
    """Stateful six-channel waveform generator (phase and level carried across chunks).

    Args:
        robot: gives the leg angles and the rated voltage.
        amplifier: gives the slew rate that sets the flyback.
    """

    def __init__(self, robot: Robot, amplifier: Amplifier):
        self.robot = robot
        self.amplifier = amplifier
        self.weights = axis_weights(robot)
        self.rated = robot.tube.rated_voltage
        # The DAC step over the rated range: 300 V / 2^16 = 4.6 mV, 0.34 nm of tip deflection.
        bits = amplifier.dac_bits
        self.lsb = 2 * self.rated / (2**bits - 1) if bits > 0 else 0.0
        self._state = {a: _AxisState() for a in AXIS_ORDER}
        self._group = _AxisState()  # the common sawtooth of the synced axes

    @property
    def levels(self) -> np.ndarray:
        """Current axis levels (V), (3,), in AXIS_ORDER."""
        return np.array([self._state[a].level for a in AXIS_ORDER])

    def reset(self) -> None:
        """Back to zero phase and zero level on every axis."""
        self._state = {a: _AxisState() for a in AXIS_ORDER}
        self._group = _AxisState()

    def generate(self, commands: dict[Axis, AxisCommand], nstep: int, dt: float) -> np.ndarray:
        """Channel voltages for the next ``nstep`` steps.

        Args:
            commands: the command of each axis; a missing axis holds its level.
            nstep: number of timesteps.
            dt: timestep, s.

        Returns:
            Voltages, (nstep, 6), V, clipped to the rated range and quantised to the DAC step.

        The stepping commands marked ``sync`` (all at one frequency) make one sawtooth together:
        the channel vector sum_k -d_k A_k w_k (d direction, A amplitude, w the axis weights)
        times one common ramp-and-flyback s(t) in [-1, 1], whose flyback is that of the largest
        channel's swing (:func:`flyback_time` of its peak). Every channel then flies back at the
        same instant, once per cycle, and each axis's share of the waveform is what its own
        sawtooth would be with that common phase and flyback.

        Raises:
            ValueError: synced stepping commands at different frequencies.
        """
        axis_values = np.empty((nstep, 3))
        synced = {a: c for a in AXIS_ORDER
                  if (c := commands.get(a, IDLE)).sync and c.mode is Mode.STEPPING
                  and c.frequency > 0 and c.amplitude > 0}
        if synced:
            self._advance_synced(synced, axis_values, nstep, dt)
        else:
            self._group.stepping = False
        for k, axis in enumerate(AXIS_ORDER):
            if axis in synced:
                continue
            cmd = commands.get(axis, IDLE)
            axis_values[:, k] = self._advance(self._state[axis], cmd, nstep, dt)
        volts = axis_values @ self.weights
        np.clip(volts, -self.rated, self.rated, out=volts)
        if self.lsb > 0:
            np.round(volts / self.lsb, out=volts)
            volts *= self.lsb
        return volts

    def _advance_synced(self, synced: dict[Axis, AxisCommand], out: np.ndarray, nstep: int,
                        dt: float) -> None:
        """Fill the synced axes' columns of ``out`` from one common sawtooth."""
        freqs = {c.frequency for c in synced.values()}
        if len(freqs) > 1:
            raise ValueError(f"synced stepping axes need one frequency, got {sorted(freqs)} Hz")
        gain = {a: c.direction * c.amplitude for a, c in synced.items()}  # axis value / (-s)
        vec = sum(-g * self.weights[AXIS_ORDER.index(a)] for a, g in gain.items())
        # The weights of x, y and theta are independent, so the peak is > 0 for amplitudes > 0.
        peak = float(np.max(np.abs(vec)))
        grp = self._group
        if not grp.stepping:
            # Enter from the level of the axis with the largest amplitude (its share of s).
            lead = max(gain, key=lambda a: abs(gain[a]))
            grp.level = self._state[lead].level * peak / gain[lead]
        # The group is a sawtooth of amplitude ``peak`` in the + direction: value -peak * s.
        values = self._advance(grp, AxisCommand.stepping(next(iter(freqs)), peak, 1), nstep, dt)
        for a, g in gain.items():
            out[:, AXIS_ORDER.index(a)] = values * (g / peak)
            st = self._state[a]
            st.level, st.stepping, st.target = float(values[-1] * g / peak), False, None

    def _advance(self, st: _AxisState, cmd: AxisCommand, nstep: int, dt: float) -> np.ndarray:
        if cmd.mode is Mode.SCANNING or cmd.frequency == 0.0 or cmd.amplitude == 0.0:
            rate = cmd.rate if cmd.mode is Mode.SCANNING else 0.0
            st.stepping = False
            if cmd.recenter or st.target is not None:
                return self._scan_recentring(st, rate, nstep, dt)
            # The level moves the tips opposite to the body: +rate (body +axis) lowers it.
            values = st.level - rate * dt * np.arange(1, nstep + 1)
            np.clip(values, -self.rated, self.rated, out=values)
            st.level = float(values[-1])
            return values
        amp = cmd.amplitude
        fly = min(flyback_time(amp, self.amplifier) * cmd.frequency,
                  self.amplifier.max_flyback_fraction)
        ramp = 1.0 - fly
        if not st.stepping or (st.phase < st.ramp and ramp != st.ramp):
            # Enter the sawtooth, or carry on after a change of frequency or amplitude, where its
            # ramp passes the current level: the phase moves on, the voltage does not jump.
            s0 = float(np.clip(-st.level / (cmd.direction * amp), -1.0, 1.0))
            st.phase = ramp * (s0 + 1.0) / 2.0
            st.stepping = True
        elif st.phase >= st.ramp:
            # Mid-flyback: finish it at the new settings from the same share of the flyback.
            st.phase = ramp + (st.phase - st.ramp) / (1.0 - st.ramp) * (1.0 - ramp)
        st.ramp = ramp
        phase = st.phase + cmd.frequency * dt * np.arange(1, nstep + 1)
        p = np.mod(phase, 1.0)
        # s rises from -1 to +1 on the ramp and falls back on the flyback; the + direction uses
        # -s (falling ramp), see the module docstring.
        s = np.where(p < ramp, -1.0 + 2.0 * p / ramp, 1.0 - 2.0 * (p - ramp) / fly)
        values = -cmd.direction * amp * s
        st.phase = float(np.mod(phase[-1], 1.0))
        st.level = float(values[-1])
        return values


    def _scan_recentring(self, st: _AxisState, rate: float, nstep: int, dt: float
                         ) -> np.ndarray:
        """Scan at ``rate``; at the end of the stroke fly back to the other end and go on."""
        out = np.empty(nstep)
        rail, slew = self.rated, self.amplifier.slew_rate
        i = 0
        while i < nstep:
            left = nstep - i
            if st.target is not None:
                gap = st.target - st.level
                need = int(np.ceil(abs(gap) / (slew * dt) - 1e-12))
                m = min(need, left)
                seg = st.level + np.sign(gap) * slew * dt * np.arange(1, m + 1)
                if m == need:
                    seg[-1] = st.target
                    st.target = None
            elif rate == 0.0:
                m, seg = left, np.full(left, st.level)
            else:
                end = -rail if rate > 0 else rail  # +rate lowers the level
                # Steps to the end of the stroke; a rate so slow (down to 1e-308 V/s) that it
                # never gets there within this call counts as left + 1 (no overflow to inf).
                per_step = abs(rate) * dt
                span = abs(end - st.level) / per_step if per_step > 0 else math.inf
                need = int(np.floor(span + 1e-12)) if span < left + 1 else left + 1
                m = min(max(need, 1), left)
                seg = st.level - rate * dt * np.arange(1, m + 1)
                np.clip(seg, -rail, rail, out=seg)
                if m >= need:
                    st.target = -end
            out[i:i + m] = seg
            st.level = float(seg[-1])
            i += m
        return out
