"""The Drake model of the robot (the ``[validate]`` extra) against MuJoCo and closed forms.

Skipped with a reason where Drake is not installed (``pip install -e '.[validate]'``).
"""

import math

import numpy as np
import pytest

pytest.importorskip("pydrake", reason="Drake is the optional [validate] extra: "
                    "pip install -e '.[validate]'")

from stickslip_mj.maps.measure import Timing  # noqa: E402
from stickslip_mj.physics.drive import Axis  # noqa: E402
from stickslip_mj.physics.hardware import GRAVITY
from stickslip_mj.physics.model import FOOT_GEOMS, build_model  # noqa: E402
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation import cross_engine as ce  # noqa: E402
from stickslip_mj.validation import drake_model as dm  # noqa: E402
from stickslip_mj.validation import reference  # noqa: E402

NOMINAL = get_preset("nominal")


@pytest.fixture(scope="module")
def robot():
    return dm.build(NOMINAL)


def test_same_total_and_tip_masses_as_the_mujoco_model(robot):
    m = build_model(NOMINAL).model
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    # Both are sums of the same floats (params.Robot), so they agree to rounding.
    assert plant.CalcTotalMass(ctx) == pytest.approx(float(m.body_mass.sum()), rel=1e-12)
    for foot in FOOT_GEOMS:
        tip = plant.GetBodyByName(foot).default_mass()
        assert tip == pytest.approx(float(m.body_mass[m.body(foot).id]), rel=1e-12)
    assert plant.GetBodyByName("platform").default_mass() == pytest.approx(
        float(m.body_mass[m.body("platform").id]), rel=1e-12)


def test_at_rest_the_feet_carry_the_weight_at_the_closed_form_penetration(robot):
    # 1 ms (500 steps) at zero volts from the closed-form rest. If Drake's pair stiffness or
    # dissipation were not k_n (its series combination of the two geometries' 2 k_n) the robot
    # would not be in equilibrium there and would heave by ~W / k_n. At equilibrium the discrete
    # solver balances the momentum to its relative tolerance (SAP: 1e-6 of the impulses), so
    # the forces and the penetrations agree with the closed form to that order; 1e-5 leaves a
    # decade for the 500 steps' accumulation of a bounded (stable) error.
    robot_ = NOMINAL.robot
    force, depth = robot.rest_contacts(1e-3)
    w = robot_.foot_load
    assert force.sum() == pytest.approx(robot_.total_mass * GRAVITY, rel=1e-5)
    np.testing.assert_allclose(depth, w / robot_.normal_stiffness, rtol=1e-5)
    np.testing.assert_allclose(force, w, rtol=1e-5)


def test_voltages_are_mujocos_to_the_bit(robot):
    point = ce.DrivePoint(Axis.X, 700, 120)
    tr_d = robot.simulate(point.commands(), 4e-3, soft_start=2e-3)
    tr_m = ce.run_mujoco(build_model(NOMINAL), [point],
                         Timing(soft_start=2e-3, settle=0.0, window=2e-3))[0]
    np.testing.assert_array_equal(tr_d.t.round(12), tr_m.t.round(12))
    np.testing.assert_array_equal(tr_d.voltage, tr_m.voltage)


def test_short_drive_point_agrees_with_the_exact_reference():
    # Rocking off (pitch and roll inertia x1000), the reduction's regime, where MuJoCo is within
    # 0.66% of the exact model (docs/contact.md). Tolerance from Drake's convergence study
    # (docs/cross_engine.md): at x 350 Hz 90 V the step moved 0.14% and 0.10% over the
    # halvings 4 -> 2 -> 1 us, so the 2 us step is within 0.25% of the converged one; the
    # friction's regularisation (stiction tolerance 1e-6 m/s) creeps a stuck foot by at most
    # 1 um/s, 0.03% of the 4.2 mm/s mean speed; the reference itself is exact to 1e-4
    # (reference.SETTLE_RTOL). Sum: 0.3%; 0.5% is the project's per-halving rule.
    robot = dm.build(NOMINAL, dm.DrakeNumerics(pitch_roll_inertia_scale=1000.0))
    point = ce.DrivePoint(Axis.X, 300, 90)
    timing = Timing(soft_start=0.02, settle=0.01, window=0.02)  # 6 whole cycles in the window
    res = ce.measure_drake(robot, [point], timing)[0]
    exact = reference.step_per_cycle(NOMINAL, "x", 300.0, 90.0)
    assert res.step_per_cycle == pytest.approx(exact, rel=5e-3)
    assert not res.rocks
    assert math.isfinite(res.foot_lift)


def test_refuses_a_preset_with_a_centre_of_mass_offset():
    from stickslip_mj.core.errors import UserError

    with pytest.raises(UserError, match="centre-of-mass offset"):
        dm.build("as-built")
