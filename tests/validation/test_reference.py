"""The exact Coulomb reference (stickslip_mj.validation.reference) and MuJoCo against it.

The tolerances are derived in the comments; the MuJoCo comparison's come from
benchmarks/reference_check.py.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.locomotion import DriveSetting, flyback_threshold
from stickslip_mj.maps.measure import Timing, measure
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive, axis_weights
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation import reference as ref
from stickslip_mj.validation import reference_model as model

NOMINAL = get_preset("nominal")
G = 9.81

# MuJoCo against the reference where the reduction holds: x drive, nominal preset, the
# platform's pitch and roll inertia raised 1000x (the rocking, which the reduction leaves out,
# switched off; benchmarks/coulomb_deficit.py), model 0.3.0 (deadbeat friction rows, impratio
# 1e8, timestep 2 us, this timing). Per drive (Hz, V), the measured |deviation| plus the change
# of the MuJoCo step from the timestep to half of it (its convergence), rounded up to the next
# 0.5 point: 50/150 0.02% + 0.01%, 150/20 0.05% + 0.04%, 300/40 0.42% + 0.003%,
# 600/15 0.05% + 0.05%, 600/150 0.02% + 0.001%: 0.5% each. (Model 0.2.0, whose stuck feet
# chattered, was 2-10% below at 15-40 V.) With the rocking on MuJoCo steps up to 33% less at
# low amplitude: that is the rocking, not the friction numerics. Re-measure with the benchmark
# when the preset's numerics or physics change.
MUJOCO_TOLERANCE = {(50.0, 150.0): 0.005, (150.0, 20.0): 0.005, (300.0, 40.0): 0.005,
                    (600.0, 15.0): 0.005, (600.0, 150.0): 0.005}
# The timing those deviations were measured with (benchmarks/reference_check.py): 30 ms soft
# start, 30 ms settling, 30 ms window (whole cycles at these drives, 1.5 at 50 Hz).
MUJOCO_TIMING = Timing(soft_start=0.03, settle=0.03, window=0.03)


def free_slider(mass: float, mu: float, force_per_volt: float = 0.0) -> model.Lumped:
    """A foot of mass ``mass`` on no spring, no damper, friction mu*mass*g; platform unused."""
    return model.Lumped(platform_mass=1.0, leg_mass=mass, stiffness=0.0, damping=0.0,
                      force_per_volt=force_per_volt, tau=math.inf,
                      friction_bound=mu * mass * G)


ATOL = np.full(5, 1e-18)


def test_slip_phase_matches_the_closed_form():
    # A body sliding at v0 under friction alone decelerates at mu*g: s = v0 t - mu g t^2 / 2
    # until it stops at t* = v0 / (mu g), s* = v0^2 / (2 mu g), then sticks (no force left).
    # The solution is a quadratic, which DOP853 (order 8) integrates exactly up to rounding,
    # and the stop is an event located by a root finder to ~1e-16 s: 1e-8 leaves a wide margin.
    mu, v0 = 0.15, 0.02
    lp = free_slider(0.03, mu)
    t_stop = v0 / (mu * G)
    st = model.State(t=0.0, x=0.0, v=0.0, s=0.0, w=v0, vf=0.0, mode=1)
    tally = model.Tally()
    model.advance(lp, st, 0.5 * t_stop, 0.0, 0.0, atol=ATOL, tally=tally)
    t = 0.5 * t_stop
    assert st.s == pytest.approx(v0 * t - mu * G * t**2 / 2, rel=1e-8)
    assert st.w == pytest.approx(v0 - mu * G * t, rel=1e-8)
    assert st.mode == 1
    model.advance(lp, st, 2 * t_stop, 0.0, 0.0, atol=ATOL, tally=tally)
    assert st.s == pytest.approx(v0**2 / (2 * mu * G), rel=1e-8)
    assert tally.slip_time == pytest.approx(t_stop, rel=1e-8)
    assert st.mode == model.STUCK and st.w == 0.0


def test_slip_under_a_constant_force_then_stick():
    # A constant push F = 0.5 mu m g along the motion: the deceleration is (mu m g - F) / m, and
    # after the stop the push is below the static bound, so the foot stays exactly there.
    mu, v0, m = 0.15, 0.01, 0.03
    lp = free_slider(m, mu, force_per_volt=1.0)
    push = 0.5 * mu * m * G  # F_a = force_per_volt * v_f with v_f held (tau = inf)
    dec = (mu * m * G - push) / m
    st = model.State(t=0.0, x=0.0, v=0.0, s=0.0, w=v0, vf=push, mode=1)
    model.advance(lp, st, 3 * v0 / dec, 0.0, 0.0, atol=ATOL)
    assert st.s == pytest.approx(v0**2 / (2 * dec), rel=1e-8)
    assert st.mode == model.STUCK


def test_stuck_feet_below_the_bound_do_not_move():
    # Nominal lumped robot at rest, a held actuator force of half the friction bound applied at
    # once: the platform rings on the legs, the needed friction M_p X'' starts at -F_a and only
    # rings down from there (|F| <= F_a < F_max), so the foot must not move at all: exactly 0.
    lp = model.Lumped.of(NOMINAL)
    lp = dataclasses.replace(lp, tau=math.inf)
    vf = 0.5 * lp.friction_bound / lp.force_per_volt
    st = model.State(t=0.0, x=0.0, v=0.0, s=0.0, w=0.0, vf=vf)
    assert model.needed_friction(lp, st.vector()) == pytest.approx(-0.5 * lp.friction_bound)
    tally = model.Tally()
    model.advance(lp, st, 0.05, 0.0, 0.0, atol=ref._tolerances(lp, NOMINAL), tally=tally)
    assert st.s == 0.0 and st.w == 0.0 and st.mode == model.STUCK
    assert tally.slip_time == 0.0 and tally.switches == 0
    # ...while 1.5 times the bound breaks it loose at once, along the push (+x).
    st = model.State(t=0.0, x=0.0, v=0.0, s=0.0, w=0.0, vf=3 * vf)
    model.advance(lp, st, 1e-4, 0.0, 0.0, atol=ref._tolerances(lp, NOMINAL))
    assert st.s > 0.0


@pytest.mark.parametrize(("f", "a", "direction"), [(600.0, 150.0, 1), (1000.0, 20.0, 1),
                                                   (350.0, 90.0, -1)])
def test_waveform_matches_the_drive(f, a, direction):
    # Drive samples the sawtooth at t = k dt (k = 1..n) from phase ramp/2; without the DAC the
    # samples must be the continuous waveform to rounding of the phase (n * eps ~ 1e-12 V);
    # with the 16-bit DAC within half a step (lsb / 2) of it.
    robot, amp = NOMINAL.robot, NOMINAL.amplifier
    saw = model.Sawtooth.of(f, a, amp, direction)
    dt, n = 1e-6, 5000
    t = dt * np.arange(1, n + 1)
    expect = np.outer(saw.value(t), axis_weights(robot)[0])
    ideal = Drive(robot, dataclasses.replace(amp, dac_bits=0)).generate(
        {Axis.X: AxisCommand.stepping(f, a, direction)}, n, dt)
    np.testing.assert_allclose(ideal, expect, rtol=0, atol=1e-9)
    drive = Drive(robot, amp)
    dac = drive.generate({Axis.X: AxisCommand.stepping(f, a, direction)}, n, dt)
    assert np.max(np.abs(dac - expect)) <= drive.lsb / 2 + 1e-9
    # The pieces are the same line segments.
    for t0, t1, v0, slope in saw.pieces(1):
        tt = np.linspace(t0, t1, 7)
        np.testing.assert_allclose(saw.value(tt), v0 + slope * (tt - t0), rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def standard():
    return ref.simulate(NOMINAL, "x", 100.0, 150.0)


def test_standard_point_is_sensible(standard):
    # At 100 Hz the ramp (~10 ms) is longer than two periods of the body-on-legs mode (4.5 ms):
    # the platform follows the stuck feet over the tips' whole swing 2 g A (the stroke), so the
    # step is close to the stroke (above 90% of it); it cannot exceed the stroke over the ramp
    # share (the platform moving at the stuck feet's ramp speed for the whole period).
    r = standard
    stroke = NOMINAL.robot.stroke
    ramp = model.Sawtooth.of(100.0, 150.0, NOMINAL.amplifier).ramp
    assert 0.9 * stroke < r.step_per_cycle < stroke / ramp
    assert ref.step_per_cycle(NOMINAL, "x", 100.0, 150.0) == r.step_per_cycle
    # Settled: the foot's and the platform's mean steps agree as the settling criterion says.
    assert r.settle_error <= ref.SETTLE_RTOL
    assert r.foot_step_per_cycle == pytest.approx(r.step_per_cycle, rel=2 * ref.SETTLE_RTOL)
    assert 0 < r.slip_fraction < 1 and r.stick_fraction == pytest.approx(1 - r.slip_fraction)
    assert r.back_slip >= 0


# make test-all: three 600 Hz reference runs, ~18 s; the other reference tests stay in make test
@pytest.mark.slow
def test_reverse_drive_mirrors_the_step():
    # The reduced equations are odd in (X, s, v): the -1 drive gives exactly the mirror motion.
    fwd = ref.simulate(NOMINAL, "x", 600.0, 150.0, settle_rtol=1e-3)
    back = ref.simulate(NOMINAL, "x", 600.0, 150.0, -1, settle_rtol=1e-3)
    assert back.step_per_cycle == pytest.approx(-fwd.step_per_cycle, rel=1e-9)
    # y is the same reduction (the forces and springs are isotropic in the plane).
    assert ref.simulate(NOMINAL, "y", 600.0, 150.0, settle_rtol=1e-3).step_per_cycle == \
        fwd.step_per_cycle


def test_below_the_quasi_static_threshold_no_step(nominal):
    a_star = ref.quasi_static_threshold(NOMINAL)
    # Both closed forms are mu M g / (6 gain), derived per leg (laws) and lumped (reference).
    assert a_star == pytest.approx(flyback_threshold(nominal), rel=1e-12)
    # At 500 Hz, above the body mode (221 Hz), the stuck platform is mass-controlled: the
    # friction it needs follows the tips' swing about its mean, ~ 3 k g A (half the flyback's
    # 6 k g A), times at most the fundamental's dynamic factor f^2 / (f^2 - f_b^2) = 1.24,
    # whatever the damping: at 0.9 A* that is ~0.56 of the bound. The feet never slip.
    r = ref.simulate(NOMINAL, "x", 500.0, 0.9 * a_star)
    assert r.slip_fraction == 0.0 and r.foot_step_per_cycle == 0.0
    assert abs(r.step_per_cycle) < 1e-9 * NOMINAL.robot.stroke


def test_zero_step_amplitude_is_where_the_feet_break_loose():
    lp = model.Lumped.of(NOMINAL)
    a0 = ref.zero_step_amplitude(NOMINAL, 500.0, xtol=1e-6)
    # By construction the held feet need exactly the bound there (root-finder tolerance).
    assert ref.peak_stuck_friction(NOMINAL, 500.0, a0) == pytest.approx(lp.friction_bound,
                                                                        rel=1e-5)
    # Just below: the periodic stuck motion is admissible and the run never slips; 1% above, the
    # feet slip within a few cycles of starting on that (inadmissible) motion.
    assert ref.simulate(NOMINAL, "x", 500.0, 0.999 * a0).slip_fraction == 0.0
    saw = model.Sawtooth.of(500.0, 1.01 * a0, NOMINAL.amplifier)
    atol = ref._tolerances(lp, NOMINAL)
    st, tally = ref.initial_state(lp, saw, atol), model.Tally()
    for c in range(3):
        for _t0, t1, v0, slope in saw.pieces(c):
            model.advance(lp, st, t1, v0, slope, atol=atol, tally=tally)
    assert tally.slip_time > 0.0


def test_refuses_what_it_cannot_reduce():
    with pytest.raises(UserError, match="'theta'.*accepted: x, y"):
        ref.step_per_cycle(NOMINAL, "theta", 500.0, 150.0)
    with pytest.raises(UserError, match="imperfections"):
        ref.step_per_cycle("as-built", "x", 500.0, 150.0)
    with pytest.raises(UserError, match="amplitude"):
        ref.step_per_cycle(NOMINAL, "x", 500.0, 151.0)
    with pytest.raises(UserError, match="frequency"):
        ref.step_per_cycle(NOMINAL, "x", float("nan"), 150.0)
    with pytest.raises(UserError, match="> 0"):
        ref.step_per_cycle(NOMINAL, "x", 0.0, 150.0)


def test_with_tube_damping_sets_what_the_model_uses():
    p = model.with_tube_damping(NOMINAL, 0.5)
    assert p.robot.tube_damping == pytest.approx(0.5, rel=1e-12)
    assert model.Lumped.of(p).damping == pytest.approx(1.5, rel=1e-12)


def test_mujoco_agrees_with_the_reference(nominal):
    # Cost guard (pytest's markers are registered in pyproject, which this test may not edit):
    # five 0.09 s runs take ~3 s at a 2 us timestep; a timestep finer than 1 us would push the
    # whole file past its 30 s budget.
    dt = nominal.model.opt.timestep
    if dt < 1e-6:
        pytest.skip(f"MuJoCo timestep {dt:g} s: the comparison would exceed its time budget")
    m = copy.copy(nominal.model)
    m.body_inertia[m.body("platform").id][:2] *= 1000.0  # no rocking: the reduction's regime
    no_rocking = dataclasses.replace(nominal, model=m)
    drives = sorted(MUJOCO_TOLERANCE)
    res = measure(no_rocking, [DriveSetting.single(Axis.X, f, a) for f, a in drives],
                  timing=MUJOCO_TIMING, nthread=2)
    for (f, a), step in zip(drives, res.step_per_cycle, strict=True):
        # settle_rtol 1e-3: five times below the tolerance.
        expect = ref.simulate(NOMINAL, "x", f, a, settle_rtol=1e-3).step_per_cycle
        assert step == pytest.approx(expect, rel=MUJOCO_TOLERANCE[f, a]), (f, a)
