"""The stick-slip laws on short physics runs (the long tables are benchmarks/locomotion.py).

Tolerances come from measurements and the convergence study (benchmarks/convergence.py). Below the
rocking regime (about 800 Hz and up, where the feet lift and the mean step depends on the last
bits of the state) the step per cycle varies by 6.4% over 178-689 Hz (the shipped nominal
calibration: 21.97-23.41 um), and the default timestep is within 2.1% of the finest at the
regular drive points.
"""

from __future__ import annotations

import numpy as np
import pytest

from stickslip_mj.maps.locomotion import (
    DriveSetting,
    LinearFit,
    back_slip,
    flyback_threshold,
    standstill_drift,
)
from stickslip_mj.maps.measure import measure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.validation import reference as ref

STEP_SPREAD = 0.064 + 0.021  # band spread of the step + numerical error, see module docstring


@pytest.fixture(scope="module")
def x_sweep(nominal):
    fs = (150.0, 300.0, 450.0)  # below the rocking regime
    return fs, measure(nominal, [DriveSetting.single(Axis.X, f, 150.0) for f in fs], nthread=2)


def test_velocity_is_linear_in_frequency(x_sweep):
    fs, res = x_sweep
    v = res.velocity[:, 0]
    # v = step * f with a step constant to STEP_SPREAD, so v/f agrees to that and the line fits.
    steps = v / np.array(fs)
    assert np.ptp(steps) / steps.mean() < STEP_SPREAD
    assert LinearFit.of(np.array(fs), v).r2 >= 0.99


def test_favoured_axis_moves_along_itself(x_sweep):
    _, res = x_sweep
    for ux, uy, w in res.velocity:
        # Nominal robot, x drive: the x drive has no mirror symmetry that forbids turning (the
        # three legs are mirror-symmetric about x = 0, not y = 0), and on the stiff contact the
        # feet carry unequal loads as the platform rocks, so their friction moments need not
        # cancel. Measured: the rotation, as foot arc at the 10 mm leg radius, is 1.9% of the
        # speed at 150 Hz and 4.7% at 700 Hz. The bound is the paper's Fig. 4 line, 0.3 u_x;
        # the lateral drift stays under 2% of the speed (measured: at most 0.8%).
        assert abs(uy) < 0.02 * ux
        assert abs(w) * 0.01 < 0.3 * ux


def test_zero_step_amplitude_threshold(nominal):
    # Below the closed-form bound A* = mu*N/(2*k*g) a flyback cannot break static friction, so
    # the net step must vanish (< 2% of the full step); above the measured threshold (10 V,
    # benchmark) the step grows monotonically with amplitude.
    a_star = flyback_threshold(nominal)
    amps = (0.8 * a_star, 30.0, 75.0, 150.0)
    steps = measure(nominal, [DriveSetting.single(Axis.X, 500.0, a) for a in amps],
                    nthread=2).step_per_cycle
    assert abs(steps[0]) < 0.02 * steps[-1]
    assert np.all(np.diff(steps[1:]) > 0)
    assert steps[1] > 0.02 * steps[-1]


def test_back_slip_is_visible_at_low_frequency_only(nominal):
    # The flyback's reaction (friction mu*m*g plus the tips' inertia, ~0.6 mm/s of body speed
    # per flyback at 150 V) reverses the body when the ramp speed is lower: at 10 Hz
    # (0.22 mm/s) the body visibly steps back during each flyback; at 200 Hz (4.4 mm/s) it
    # only slows down.
    cases = {10.0: None, 200.0: None}
    for f in cases:
        (tr,) = run_open_loop(nominal, {Axis.X: AxisCommand.stepping(f, 150.0, 1)},
                              0.03 + 2.0 / f, soft_start=0.03, record_every=2)
        cases[f] = back_slip(tr, Axis.X, f, t0=0.03 + 1.0 / f)
    assert cases[10.0].per_cycle.min() > 0.0
    assert cases[200.0].per_cycle.max() == 0.0


def test_top_speed_is_bounded_by_the_rigid_coulomb_robot(nominal):
    ux = measure(nominal, [DriveSetting.single(Axis.X, 1400.0, 150.0)], nthread=1).velocity[0, 0]
    # The free stroke (22.2 um at 150 V) per cycle, 31 mm/s at 1.4 kHz, is not a bound: the exact
    # Coulomb reference (the same robot without tilt) steps 30.5 um per cycle there, because the
    # tips swing past their stroke near their resonance and the body coasts through part of the
    # flyback. The rigid robot is the bound the rocking can only lower (rocking on costs 4-33% at
    # 50-600 Hz and gains at most 1.4%, benchmarks/coulomb_deficit.py; margin 5%): and the robot
    # must still reach half the stroke speed. Model 0.2.0 reached 20.8 mm/s here, model 0.3.0
    # about 36 mm/s; on 4.1.0 0.2.0 gave 15.1 mm/s (docs/engine.md): the top speed lies in the
    # rocking regime and is this model's prediction, not the robot's.
    rigid = ref.step_per_cycle(nominal.preset, "x", 1400.0, 150.0) * 1400.0
    ideal = nominal.preset.robot.stroke * 1400.0
    assert 0.5 * ideal < ux < 1.05 * rigid


def test_favoured_channels_stay_inside_the_fig4_bound(as_built):
    # Below the rocking regime (x 400 Hz, y 280 Hz, the 1200/840 ratio of the benchmark).
    s = {"x": {Axis.X: AxisCommand.stepping(400, 150, 1)},
         "y": {Axis.Y: AxisCommand.stepping(280, 150, 1)}}
    lever = np.array([1.0, 1.0, 0.01])  # theta as foot arc at the leg radius
    vx, vy = measure(as_built, list(s.values()), nthread=2).velocity * lever
    cross_x = np.linalg.norm(vx[1:]) / abs(vx[0])
    cross_y = np.linalg.norm(vy[[0, 2]]) / abs(vy[1])
    # Favoured axes: a few % of cross-axis motion from the as-built imperfections and the
    # uneven foot loads, inside the paper's Fig. 4 bound of 0.3 |u_x| (measured 3.6-6.1% on
    # models 0.2.0 and 0.3.0 and on MuJoCo 4.0.1 and 4.1.0). This test used to assert that the
    # mixed drive x + y errs more than either axis here; that flips with the engine version and
    # with the friction rows (docs/engine.md), so it is not the robot's: the Fig. 2 ordering is
    # asserted over a map (tests/maps/test_errormap.py), where it survives both.
    assert max(cross_x, cross_y) < 0.3


# make test-all: a long zero-drive run, ~12 s; test_measure's standstill tests stay in make test
@pytest.mark.slow
def test_standstill_drift_is_below_one_percent_of_a_step(nominal):
    volts = np.array([100.0, -60.0, -40.0, 100.0, 80.0, 30.0])
    dr = standstill_drift(nominal, volts, duration=1.0)
    step = 22.0e-6  # the smallest full-amplitude step of the band (benchmark)
    assert dr.displacement < 0.01 * step
    assert dr.rotation * 0.01 < 0.01 * step
