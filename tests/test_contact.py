"""The foot contact, measured on the simulation and held against the materials' closed forms.

The contact stiffness and damping come from Hertz's and Mindlin's contact of the ruby ball on
float glass (``stickslip_mj.physics.params.Contact``). These tests recompute the closed forms
here from the raw material constants, rest the robot on the plate, and read the static penetration,
the
vertical mode and the creep of stuck feet off the simulation.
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
from stickslip_mj.physics.model import FOOT_GEOMS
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
    # The normal spring alone: the same model with frictionless feet (condim 1). With friction,
    # MuJoCo's elliptic cone at impratio 100 couples the tangential regulariser into the normal
    # rows, and the robot rests 1.1% higher (measured; README, "The contact and the tube").
    m = copy.copy(nominal.model)
    for g in FOOT_GEOMS:
        m.geom_condim[m.geom(g).id] = 1
    frictionless = dataclasses.replace(nominal, model=m)
    d = _state_data(frictionless, settled_state(frictionless))
    assert d.ncon == 3
    pen = -np.array([d.contact.dist[i] for i in range(3)])
    # A penalty spring under W rests at W / k_n. MuJoCo's soft constraint with impedance d
    # rests at (1 - d) W / k_n (the rest of the load is carried by the constraint's
    # regularisation), and the settling leaves no more than that again: tolerance 2 d.
    imp = nominal.preset.numerics.contact_impedance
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


def test_stuck_feet_do_not_creep(nominal):
    """Tubes held at up to 100 V for 1 s: the feet, loaded below the Coulomb limit, stay put.

    The hold is a body translation (92 V of the x axis on every channel, which the platform
    follows) plus a radial breathing of 8 V on all three legs, which a rigid platform cannot
    follow: each foot is meant to carry k g 8 V = 11 mN, below its limit mu m g / 3 = 14.7 mN.
    Measured: after the 0.1 s ramp every foot's friction sits at the limit (also without the
    breathing, and with 3 no-slip iterations), which the quasi-static picture does not
    explain; the feet are loaded and the test holds them to the creep requirement: below 1% of
    one full step (22 um, the free stroke at 150 V) per second.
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
    # The hold loads the feet (tangential force up to the Coulomb limit, 1e-6 for rounding).
    mu = nominal.preset.robot.friction
    assert ratio.min() > 0.5 * mu and ratio.max() <= mu * (1 + 1e-6)
    for _ in range(50):  # 1 s in 20 ms chunks (the states of one chunk fit in memory)
        states, _ = rollout.rollout(m, data, state[None], hold)
        state = states[0, -1]
    end, _ = feet(state)
    creep = np.hypot(*(end - start).T)
    stroke = 2 * 150.0 * nominal.preset.robot.tube.deflection_per_volt
    assert creep.max() < 0.01 * stroke
