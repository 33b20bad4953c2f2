"""The modes at rest with the feet stuck: MuJoCo's linearisation against the closed form, and
free ring-downs against the linearisation (stickslip_mj.validation, docs/modes.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stickslip_mj.core.errors import UserError
from stickslip_mj.figures.modes import plot_ring_down
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation.modes import (
    MODE_NAMES,
    STUCK_RATIO,
    closed_form_modes,
    compare_modes,
    linearised_modes,
)
from stickslip_mj.validation.ringdown import RingDown, fit_damped_sinusoid, ring_down


@pytest.fixture(scope="module")
def comparison(nominal):
    return compare_modes(nominal)


@pytest.mark.parametrize("name", MODE_NAMES)
def test_linearised_frequency_matches_the_closed_form(comparison, name):
    """The issue's goal: each of the six platform modes within 2% of the closed form.

    What separates the two is expected far below that: MuJoCo's soft normal constraint is the
    penalty spring to O(d) = 1e-3 in stiffness (test_contact.py's static penetration), so
    5e-4 in frequency; the semi-implicit step shifts a frequency by (w dt)^2 / 24 = 2e-5 at
    1.6 kHz; gravity's geometric stiffness, left out of the closed form, is 3e-5 of the
    rocking stiffness; the finite differences scatter by 4e-4 (FD_EPS's comment). The test
    asserts the goal, 2%.
    """
    k = comparison.names.index(name)
    assert comparison.relative_difference[k] == pytest.approx(0.0, abs=0.02)


def test_the_feet_are_stuck_in_the_linearisation(comparison, nominal):
    """Stuck feet leave the step map one eigenvalue structure: the six platform modes
    oscillate; each foot's two friction rows cancel its tangential velocity within a step (six
    eigenvalues near 0) and leave where it stands unrestored (six at 1); the six actuator
    filters are real. No tip mode oscillates: the tip masses are the feet."""
    lin = comparison.linearised
    assert sorted(m.name for m in lin.modes) == sorted(MODE_NAMES)
    assert (lin.n_deadbeat, lin.n_drift, lin.n_other) == (6, 6, nominal.model.na)
    assert lin.friction_ratio.max() < STUCK_RATIO


def test_closed_form_decoupled_modes_have_their_textbook_frequencies():
    """On the symmetric tripod heave and yaw decouple: sqrt(3 k_n / m) with the whole mass
    (the tips move with the feet) and sqrt(3 k r^2 / I_zz) (the tips do not move in yaw);
    without the foot height's coupling the sway is sqrt(3 k / m_p). Exact up to roundoff."""
    robot = get_preset("nominal").robot
    cf, flat = closed_form_modes("nominal"), closed_form_modes("nominal", coupled=False)
    hz = 1 / (2 * math.pi)
    assert cf.mode("heave").frequency_hz == pytest.approx(
        hz * math.sqrt(3 * robot.normal_stiffness / robot.total_mass), rel=1e-12)
    assert cf.mode("yaw").frequency_hz == pytest.approx(
        hz * math.sqrt(3 * robot.tube.stiffness * robot.leg_radius**2
                       / robot.platform_inertia[2]), rel=1e-12)
    assert flat.mode("sway x").frequency_hz == pytest.approx(
        hz * math.sqrt(3 * robot.tube.stiffness / robot.platform_mass), rel=1e-12)
    # The coupling lowers the sway (the platform tilts as the tubes bend).
    assert cf.mode("sway x").frequency_hz < flat.mode("sway x").frequency_hz


@pytest.mark.parametrize("name", ["sway x", "yaw", "heave", "pitch"])
def test_ring_down_frequency_matches_the_linearisation(nominal, comparison, name):
    """A free ring-down of the nonlinear model, kicked in the mode's shape, oscillates at the
    linearised frequency to the fit's resolution 1 / T_record (the periodogram's bin, which
    seeds the least-squares fit), with the feet stuck throughout. 25 periods: 4%."""
    rd = ring_down(nominal, comparison.linearised, name, periods=25)
    assert abs(rd.frequency_hz - rd.linearised_hz) < rd.resolution_hz
    assert rd.max_friction_ratio < STUCK_RATIO and rd.min_normal_force > 0


def test_fit_recovers_a_damped_sinusoid():
    """The fit on an exact damped sinusoid returns its parameters (noise-free: to roundoff
    of the least squares, 1e-9)."""
    t = np.arange(2000) * 1e-5
    f, zeta, a, phi, c = 210.0, 4e-3, 2.0, 0.3, 0.1
    w = 2 * math.pi * f
    y = a * np.exp(-zeta * w * t) * np.cos(w * math.sqrt(1 - zeta**2) * t + phi) + c
    got = fit_damped_sinusoid(t, y)
    np.testing.assert_allclose(got, (f, zeta, a, phi, c), rtol=1e-9)


def test_bad_arguments_are_refused(nominal, comparison):
    with pytest.raises(UserError, match="eps"):
        linearised_modes(nominal, eps=-1.0)
    with pytest.raises(UserError, match="periods"):
        ring_down(nominal, comparison.linearised, "heave", periods=1)
    with pytest.raises(UserError, match="no mode named"):
        comparison.linearised.mode("wobble")


def test_ring_down_plot_draws_signal_envelope_and_fit():
    t = np.linspace(0, 0.01, 400)
    rd = RingDown(name="heave", t=t, signal=np.cos(2 * math.pi * 1000 * t), frequency_hz=1000.0,
                  damping_ratio=0.0, amplitude=1.0, phase=0.0, offset=0.0, record_time=0.01,
                  linearised_hz=1000.0, linearised_damping=0.0, max_friction_ratio=0.0,
                  min_normal_force=0.1)
    artists = plot_ring_down(rd)
    assert len(artists) == 4
    np.testing.assert_allclose(artists[0].get_ydata(), rd.signal)
