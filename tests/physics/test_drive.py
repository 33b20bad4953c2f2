"""Sawtooth drive: waveform shape, slew-set flyback, phase continuity, modes, superposition."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.drive import (
    Axis,
    AxisCommand,
    Drive,
    axis_weights,
    flyback_time,
    validate_stepping,
)
from stickslip_mj.physics.hardware import Amplifier, Robot

DT = 1e-6
# The waveform shapes are checked with an ideal converter; the DAC step is tested on its own.
# An unshaped amplifier (flyback set by the slew rate alone) for the waveform-shape tests; the
# shaped flyback has its own test below.
ROBOT, AMP = Robot(), Amplifier(dac_bits=0, min_flyback=0.0)


def test_shaped_flyback_lasts_one_tip_period_at_least():
    amp = Amplifier()
    period = 1.0 / ROBOT.tip_resonance_hz
    assert amp.min_flyback == pytest.approx(period, rel=1e-12)
    assert flyback_time(150.0, amp) == pytest.approx(period, rel=1e-12)  # 100 us slewed
    assert flyback_time(10.0, amp) == pytest.approx(period, rel=1e-12)
    slow = Amplifier(slew_rate=1e6)  # 300 us slewed: longer than the period, kept
    assert flyback_time(150.0, slow) == pytest.approx(300e-6, rel=1e-12)
    w = Drive(ROBOT, Amplifier(dac_bits=0)).generate(
        {Axis.X: AxisCommand.stepping(1000.0, 150.0, 1)}, 2000, DT)[:, 1]
    dw = np.diff(w)
    # The flyback runs against the ramp: the rarer sign of the slope, over two flybacks.
    n_fly = min(np.count_nonzero(dw > 0), np.count_nonzero(dw < 0)) / 2
    # Each end of the flyback falls inside a sample, so the count is exact to two samples.
    assert abs(n_fly - period / DT) <= 2


def axis_wave(cmd: AxisCommand, n: int, axis: Axis = Axis.X, chunks: int = 1) -> np.ndarray:
    drive = Drive(ROBOT, AMP)
    k = n // chunks
    parts = [drive.generate({axis: cmd}, k, DT) for _ in range(chunks)]
    v = np.concatenate(parts)
    # Leg 0 sits at 90 degrees: its tangential pair carries -x, its radial pair +y.
    return {Axis.X: -v[:, 1], Axis.Y: v[:, 0], Axis.THETA: v[:, 1]}[axis]


def test_flyback_duration_is_set_by_the_slew_rate():
    f, a = 500.0, 150.0
    w = axis_wave(AxisCommand.stepping(f, a, +1), 4000)
    rising = np.diff(w) > 0  # the + direction's flyback rises
    # One period holds one flyback of 2A / slew seconds; the step count is exact to one sample.
    per_period = int(round(1 / f / DT))
    n_fly = rising[:per_period].sum()
    assert abs(n_fly - flyback_time(a, AMP) / DT) <= 1
    assert w.max() == pytest.approx(a, abs=2 * a / (n_fly))
    assert w.min() == pytest.approx(-a, abs=2 * a * f * DT / (1 - f * flyback_time(a, AMP)) * 2)
    # The flyback time does not depend on the frequency (slew, not duty cycle).
    w2 = axis_wave(AxisCommand.stepping(2 * f, a, +1), 4000)
    assert (np.diff(w2) > 0)[:per_period // 2].sum() == n_fly


def test_direction_flips_the_waveform():
    up = axis_wave(AxisCommand.stepping(700, 100, +1), 3000)
    down = axis_wave(AxisCommand.stepping(700, 100, -1), 3000)
    # Both start from level 0 on their ramp, so they are mirror images sample by sample.
    np.testing.assert_allclose(up, -down, atol=1e-9)


def test_phase_is_continuous_across_chunks_and_frequency_changes():
    one = axis_wave(AxisCommand.stepping(800, 120, 1), 6000)
    many = axis_wave(AxisCommand.stepping(800, 120, 1), 6000, chunks=6)
    # Phase accumulates in double precision: chunking changes only rounding (1e-9 V).
    np.testing.assert_allclose(one, many, atol=1e-9)
    drive = Drive(ROBOT, AMP)
    a = drive.generate({Axis.X: AxisCommand.stepping(800, 120, 1)}, 1000, DT)
    b = drive.generate({Axis.X: AxisCommand.stepping(1000, 120, 1)}, 1000, DT)
    # On a ramp, a frequency change moves on from the same voltage: no jump larger than one
    # sample of the new ramp (2 A f dt / ramp share).
    ramp_step = 2 * 120 * 1000 * DT / (1 - 1000 * flyback_time(120, AMP))
    jump = np.abs(b[0] - a[-1]).max()
    assert jump <= ramp_step * 1.0001
    c = drive.generate({Axis.X: AxisCommand.stepping(1000, 60, 1)}, 1000, DT)
    assert np.abs(c[0] - b[-1]).max() <= 2 * 60 * 1000 * DT / (1 - 1000 * flyback_time(60, AMP)
                                                               ) * 1.0001 + 1e-9


def test_scanning_moves_within_the_stroke_without_flyback():
    w = axis_wave(AxisCommand.scanning(1e5), 3000)  # 100 V/ms towards +x: the level falls
    assert np.all(np.diff(w) <= 0)
    assert w.min() >= -ROBOT.tube.rated_voltage
    assert w[-1] == -ROBOT.tube.rated_voltage  # held at the stroke end, no flyback


def test_mode_switch_keeps_the_level():
    drive = Drive(ROBOT, AMP)
    drive.generate({Axis.X: AxisCommand.scanning(4e4)}, 1000, DT)  # level -40 V
    before = drive.levels[0]
    v = drive.generate({Axis.X: AxisCommand.stepping(300, 100, 1)}, 10, DT)
    assert abs(-v[0, 1] - before) < 2 * 100 * 300 * DT * 1.1


def test_superposition_is_clipped_to_the_rated_voltage():
    drive = Drive(ROBOT, AMP)
    v = drive.generate({Axis.X: AxisCommand.stepping(600, 150, 1),
                        Axis.THETA: AxisCommand.stepping(400, 150, 1)}, 5000, DT)
    assert np.abs(v).max() == pytest.approx(150.0)
    assert np.mean(np.abs(v) >= 150.0) > 0.01  # clipping happens in mixed requests


def test_axis_weights_are_unit_motions_of_each_foot():
    w = axis_weights(ROBOT)
    for i, a in enumerate(ROBOT.leg_angles):
        radial = np.array([math.cos(a), math.sin(a)])
        tangential = np.array([-math.sin(a), math.cos(a)])
        to_xy = np.stack([radial, tangential], axis=1)  # electrode coordinates -> body xy
        np.testing.assert_allclose(to_xy @ w[0, 2 * i:2 * i + 2], [1, 0], atol=1e-12)
        np.testing.assert_allclose(to_xy @ w[1, 2 * i:2 * i + 2], [0, 1], atol=1e-12)
        np.testing.assert_allclose(to_xy @ w[2, 2 * i:2 * i + 2], tangential, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(f=st.floats(1, 3000), a=st.floats(0.5, 150))
def test_waveform_stays_within_its_amplitude(f, a):
    if flyback_time(a, AMP) * f > AMP.max_flyback_fraction:
        return
    w = axis_wave(AxisCommand.stepping(f, a, 1), 2000)
    assert np.abs(w).max() <= a * (1 + 1e-12)


@pytest.mark.parametrize("f,a,match", [
    (float("nan"), 10, "frequency nan"), (-1, 10, "frequency -1"),
    (100, 151, "rated range"), (100, float("nan"), "amplitude nan"),
    (6000, 150, "too high"),
])
def test_bad_settings_are_refused(f, a, match):
    with pytest.raises(UserError, match=match):
        validate_stepping(f, a, rated_voltage=150.0, amplifier=AMP)


def test_recentring_scan_flies_back_at_the_rail_and_goes_on():
    rate = 2e5  # V/s: 300 V of stroke in 1.5 ms
    w = axis_wave(AxisCommand.scanning(rate, recenter=True), 4000)
    d = np.diff(w)
    scan, fly = d < 0, d > 0
    # The scan slope is the commanded rate; each flyback rises at the slew rate and spans the
    # whole stroke, so there are exactly as many flybacks as rail hits in the window.
    np.testing.assert_allclose(-d[scan][1:-1], rate * DT, rtol=1e-9, atol=1e-9)
    assert np.abs(w).max() <= ROBOT.tube.rated_voltage + 1e-9
    rises = np.flatnonzero(np.diff(fly.astype(int)) == 1)
    assert len(rises) >= 2
    assert d[fly].max() <= AMP.slew_rate * DT * (1 + 1e-12)


def test_output_is_quantised_to_the_dac_step():
    amp = Amplifier(min_flyback=0.0)  # 16 bits over +-150 V
    drive, ideal = Drive(ROBOT, amp), Drive(ROBOT, AMP)
    cmd = {Axis.X: AxisCommand.stepping(700, 120, 1), Axis.THETA: AxisCommand.scanning(3e3)}
    q, v = drive.generate(cmd, 3000, DT), ideal.generate(cmd, 3000, DT)
    lsb = 300.0 / (2**16 - 1)
    assert drive.lsb == pytest.approx(lsb)
    np.testing.assert_allclose(q / lsb, np.round(q / lsb), atol=1e-6)
    assert np.abs(q - v).max() <= lsb / 2 * (1 + 1e-9)
