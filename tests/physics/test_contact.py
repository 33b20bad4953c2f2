"""The foot contact, measured on the simulation and held against the materials' closed forms.

The contact stiffness and damping come from Hertz's and Mindlin's contact of the ruby ball on
float glass (``stickslip_mj.physics.params.Contact``). These tests recompute the closed forms
here from the raw material constants, rest the robot on the plate, and read the static penetration,
the vertical mode and the creep of stuck feet off the simulation.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import mujoco
import numpy as np
import pytest
from mujoco import rollout

from stickslip_mj.physics.drive import axis_weights
from stickslip_mj.physics.model import (
    FOOT_GEOMS,
    FOOT_PAIRS,
    FRICTION_GAIN,
    build_model,
    friction_row_gains,
)
from stickslip_mj.physics.sim import settled_state

G = 9.81


def hertz_series_stiffness(robot) -> float:
    """k_n from the materials, computed here independently of params.py's properties."""
    c, t = robot.contact, robot.tube
    e_star = 1 / ((1 - c.foot.poisson**2) / c.foot.youngs_modulus
                  + (1 - c.plate.poisson**2) / c.plate.youngs_modulus)
    w = robot.total_mass * G / 3
    a = (3 * w * robot.foot_radius / (4 * e_star)) ** (1 / 3)
    di = t.outer_diameter - 2 * t.wall
    axial = t.youngs_modulus * math.pi / 4 * (t.outer_diameter**2 - di**2) / t.length
    return 1 / (1 / (2 * e_star * a) + 1 / axial)


def _state_data(built, state):
    m = built.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    return d


def test_static_penetration_is_the_weight_over_the_hertz_stiffness(nominal):
    robot = nominal.preset.robot
    k_n = hertz_series_stiffness(robot)
    # The normal spring alone (frictionless feet, condim 1) and the model itself: the feet carry
    # no tangential load at rest, so the friction rows must not change the rest. (Model 0.2.0's
    # chattering friction rows, at the cone every step, left the robot 1.1% higher.)
    m = copy.copy(nominal.model)
    for p in FOOT_PAIRS:
        m.pair_dim[m.pair(p).id] = 1
    frictionless = dataclasses.replace(nominal, model=m)
    imp = nominal.preset.numerics.contact_impedance
    for built in (frictionless, nominal):
        d = _state_data(built, settled_state(built))
        assert d.ncon == 3
        pen = -np.array([d.contact.dist[i] for i in range(3)])
        # A penalty spring under W rests at W / k_n. MuJoCo's soft constraint with impedance d
        # rests at (1 - d) W / k_n (the rest of the load is carried by the constraint's
        # regularisation), and the settling leaves no more than that again: tolerance 2 d.
        np.testing.assert_allclose(pen, robot.total_mass * G / 3 / k_n, rtol=2 * imp)


def test_vertical_mode_is_sqrt_of_three_k_n_over_m(nominal):
    robot = nominal.preset.robot
    k_n = hertz_series_stiffness(robot)
    f_expected = math.sqrt(3 * k_n / robot.total_mass) / (2 * math.pi)
    m = nominal.model
    state = settled_state(nominal)
    state[1 + m.nq + 2] = 1e-4  # heave kick: 0.1 mm/s upward, far below lift-off (~1 mm/s)
    dt = m.opt.timestep
    n = int(round(0.03 / dt))
    states, _ = rollout.rollout(m, mujoco.MjData(m), state[None], np.zeros((1, n, m.nu)))
    z = states[0, :, 1 + 2]
    z = z - z.mean()
    up = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    # Linear interpolation of each upward zero crossing; the period is the mean spacing.
    tc = (up + -z[up] / (z[up + 1] - z[up])) * dt
    f = (len(tc) - 1) / (tc[-1] - tc[0])
    # Errors: the damped frequency is lower by zeta^2 / 2 = 5e-5 (zeta = 0.0097); the
    # semi-implicit step shifts it by (w dt)^2 / 24 = 2e-5; the impedance couples the three
    # contacts to O(d) = 1e-3; crossing times interpolate to << dt over ~50 periods.
    # Tolerance 2e-3.
    assert f == pytest.approx(f_expected, rel=2e-3)


def _per_step(built, state, volts, nstep):
    """Step ``nstep`` times at constant ``volts`` from ``state``; per step and foot: the friction
    ratio |F_t| / F_n (N/N) and the foot's tangential speed (m/s), both (nstep, 3)."""
    m = built.model
    d = _state_data(built, state)
    d.ctrl[:] = volts
    feet = [m.body(g).id for g in FOOT_GEOMS]
    pairs = {m.pair_geom2[m.pair(p).id]: k for k, p in enumerate(FOOT_PAIRS)}
    ratio, speed = np.full((nstep, 3), np.nan), np.zeros((nstep, 3))
    f6, v6 = np.zeros(6), np.zeros(6)
    for n in range(nstep):
        mujoco.mj_step(m, d)
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            ratio[n, pairs[d.contact.geom2[c]]] = math.hypot(f6[1], f6[2]) / f6[0]
        for k, b in enumerate(feet):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)
            speed[n, k] = math.hypot(v6[3], v6[4])
    return ratio, speed


def _creep_bound(built) -> float:
    """The creep requirement as a speed: 1% of one full step (the free stroke at the rated
    voltage, 22 um) per second. A foot below it at every step creeps less than that."""
    return 0.01 * built.preset.robot.stroke


@pytest.mark.parametrize("numerics", [{}, {"timestep": 0.5e-6},
                                      {"solver": "Newton", "tolerance": 1e-10}],
                         ids=["default", "finest", "newton"])
def test_feet_at_rest_stick_every_step(nominal, numerics):
    """At rest at 0 V no foot is loaded tangentially, so no foot's friction may sit at the cone.

    Model 0.2.0 failed this: with the friction rows damped as the normal row, their per-step gain
    was 15 (> 2, model.friction_solref), and every foot's friction flipped between +-mu N each
    step, the foot at +-mu N dt / (2 m_tip) (717 um/s at 2 us). 10 ms, every step, every foot.
    The default solver is PGS, the cheapest of benchmarks/convergence.py that holds it; Newton,
    the former default, holds it too (CG does not: its feet move at up to 0.5 um/s at rest,
    docs/solver.md).
    """
    built = build_model(nominal.preset.with_numerics(**numerics)) if numerics else nominal
    mu = built.preset.robot.friction
    dt = built.model.opt.timestep
    ratio, speed = _per_step(built, settled_state(built), np.zeros(6), int(round(0.01 / dt)))
    assert not np.isnan(ratio).any()  # every foot in contact at every step
    assert ratio.max() < 0.5 * mu
    assert speed.max() < _creep_bound(built)


def test_held_feet_stick_every_step(nominal):
    """Tubes ramped over 0.1 s to a body translation (92 V of the x axis on every channel) and
    held: the platform follows the tubes, the feet carry no load, and stay stuck every step."""
    m = nominal.model
    dt = m.opt.timestep
    volts = 92.0 * axis_weights(nominal.preset.robot)[0]
    nramp = int(round(0.1 / dt))
    ramp = (np.arange(1, nramp + 1)[:, None] / nramp) * volts
    states, _ = rollout.rollout(m, mujoco.MjData(m), settled_state(nominal)[None], ramp[None])
    ratio, speed = _per_step(nominal, states[0, -1], volts, int(round(0.01 / dt)))
    assert ratio.max() < 0.5 * nominal.preset.robot.friction
    assert speed.max() < _creep_bound(nominal)


def test_friction_rows_stick_in_one_step(nominal, as_built):
    """The friction rows' closed-loop gain per step, read off MuJoCo's own constraint data at
    rest (b dt A_t / (A_t + R_f), model.friction_row_gains), is the design's FRICTION_GAIN
    (model.friction_solref): below 2, where a row would overshoot every step. Each robot's rows
    use its foot0's A_t; the as-built centre-of-mass offset moves the other feet's A_t by 2e-4
    (measured), tolerance 1e-3."""
    for built in (nominal, as_built):
        gain = friction_row_gains(built.model, _state_data(built, settled_state(built)))
        assert gain.shape == (3, 2)  # three feet, two friction rows each
        np.testing.assert_allclose(gain, FRICTION_GAIN, rtol=1e-3)


def test_stuck_feet_do_not_creep(nominal):
    """Tubes held at up to 100 V for 1 s: the feet, loaded below the Coulomb limit, stay put.

    The hold is a body translation (92 V of the x axis on every channel, which the platform
    follows) plus a radial breathing of 8 V on all three legs, which a rigid platform cannot
    follow: each foot carries k g 8 V = 11.4 mN, 0.78 of its limit mu m g / 3 = 14.7 mN. (Model
    0.2.0 could not hold it: its feet chattered at the limit and the load was not carried.) The
    feet must carry that load strictly inside the cone, and creep less than 1% of one full step
    (22 um, the free stroke at 150 V) per second: with the friction rows' deadbeat damping a
    foot holding F creeps at F R_f dt A_t / (A_t + R_f) = 7.4 nm/s here (docs/contact.md).
    """
    m = nominal.model
    dt = m.opt.timestep
    volts = 92.0 * axis_weights(nominal.preset.robot)[0] + 8.0 * np.array([1, 0, 1, 0, 1, 0])
    state = settled_state(nominal)
    data = mujoco.MjData(m)
    # A slow ramp (22 periods of the lightly damped 221 Hz body mode) leaves that mode nearly
    # at rest, so its ringing does not push the feet to their limit.
    nramp = int(round(0.1 / dt))
    ramp = (np.arange(1, nramp + 1)[:, None] / nramp) * volts
    states, sens = rollout.rollout(m, data, state[None], ramp[None])
    state = states[0, -1]
    hold = np.tile(volts, (int(round(0.02 / dt)), 1))[None]
    states, _ = rollout.rollout(m, data, state[None], hold)  # settle at the hold
    state = states[0, -1]

    def feet(s):
        d = _state_data(nominal, s)
        friction = []
        for i in range(d.ncon):
            f = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f)
            friction.append(math.hypot(f[1], f[2]) / f[0])
        xy = np.array([d.geom_xpos[m.geom(g).id][:2] for g in FOOT_GEOMS])
        return xy, np.array(friction)

    start, ratio = feet(state)
    # The quasi-static load (0.78 mu) is carried: above half the cone, below the cone.
    mu = nominal.preset.robot.friction
    assert ratio.min() > 0.5 * mu and ratio.max() < mu
    for _ in range(50):  # 1 s in 20 ms chunks (the states of one chunk fit in memory)
        states, _ = rollout.rollout(m, data, state[None], hold)
        state = states[0, -1]
    end, _ = feet(state)
    creep = np.hypot(*(end - start).T)
    stroke = 2 * 150.0 * nominal.preset.robot.tube.deflection_per_volt
    assert creep.max() < 0.01 * stroke
