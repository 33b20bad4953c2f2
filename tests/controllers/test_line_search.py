"""Armijo's sufficient decrease on the sampled laws (controllers/line_search.py)."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import ScenarioError, scenario_from_dict, simulate
from controllers.line_search import HALVINGS, LineSearch, descent_value
from controllers.random_scenarios import random_scenario
from controllers.se2 import se2_step
from controllers.shaping import Shaping, body_gradient

# Random world 32 (benchmarks/random_worlds.py): without the search the favoured law stalls at
# 10 s on this pose, 107 mm from the goal, 4.2 mm from an obstacle, oscillating with period 2
# along its body x axis (the pose is the sample at t = 10 s of that run, k = 8 as "auto" picks).
STALL = np.array([0.00887074437143852, -0.06110741783685691, 1.4575227424125723])


def _world32(**controller):
    data = random_scenario(32)
    if controller:
        data["controller"] = controller
    scen = scenario_from_dict(data)
    return scen, scen.with_k(8.0)


def _w(nav, shaping, q):
    return descent_value(np.asarray(nav.log_value(q)), Shaping(shaping))


def test_world_32_oscillation_is_gone():
    # No velocity error, so the step is the command's alone and Armijo's condition holds at
    # every sample: W must fall strictly at every period (not merely on average). 2 s (200
    # periods) shows both behaviours: without the search the commands repeat with period 2
    # from the first periods on and the distance does not change by 0.1 mm (one step).
    scen, nav = _world32()
    ctrl = scen.make_controller("favoured", nav)
    assert ctrl.line_search is not None
    run = dict(q0=STALL, dt=scen.controller.dt, t_end=2.0, seed=0)
    plain = simulate(scen.world, nav, dataclasses.replace(ctrl, line_search=None), None, **run)
    searched = simulate(scen.world, nav, ctrl, None, **run)
    tail = plain.u[-20:, 0]
    np.testing.assert_allclose(tail[1:], -tail[:-1], rtol=1e-12)  # +-u, period 2
    assert abs(plain.distance[-1] - plain.distance[0]) < 1e-4
    w = _w(nav, "log", searched.pose)
    assert np.all(np.diff(w) < 0)
    assert searched.distance[0] - searched.distance[-1] > 1e-3  # ten steps' worth at least
    assert not searched.collided
    # the search acted: some of the searched run's commands are the law's, shortened
    law, _ = dataclasses.replace(ctrl, line_search=None).commands(searched.pose[:-1])
    shortened = np.abs(searched.u[:-1]).sum(axis=1) < np.abs(law).sum(axis=1)
    assert 0 < shortened.sum() < len(shortened)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 59), law=st.sampled_from(["favoured", "whole-space"]),
       shaping=st.sampled_from(["log", "none"]), pick=st.integers(0, 2**31 - 1))
def test_search_keeps_the_law_and_takes_the_largest_step(seed, law, shaping, pick):
    # On random free poses of random worlds: the searched command is the law's times one
    # power of two s (exact in floating point, so the direction, the axis and the sign are
    # the law's and |s u_j| <= |u_j| < u_j^max); s = 1 leaves the command bit for bit; s < 1
    # meets Armijo's condition while 2 s does not; s = 1 either meets it or no s of the
    # ladder does (the fallback to the paper's command).
    data = random_scenario(seed)
    data["controller"] = {"shaping": shaping}
    scen = scenario_from_dict(data)
    nav = scen.with_k(8.0)
    ctrl = scen.make_controller(law, nav)
    search = ctrl.line_search
    rng = np.random.default_rng(pick)
    q = np.column_stack([scen.world.sample_free(rng, 8), rng.uniform(-np.pi, np.pi, 8)])
    plain_u, _ = dataclasses.replace(ctrl, line_search=None).commands(q)
    u, _ = ctrl.commands(q)
    grad = body_gradient(nav, q, shaping)
    rate = np.sum(grad * plain_u, axis=1)
    if shaping == "none":
        rate = rate / np.exp(nav.log_value(q))
    w0 = _w(nav, shaping, q)

    def armijo(i, s):
        step = se2_step(q[i:i + 1], s * plain_u[i:i + 1], search.dt)
        return _w(nav, shaping, step)[0] <= w0[i] + search.armijo * s * search.dt * rate[i]

    for i in range(len(q)):
        nz = plain_u[i] != 0
        if not nz.any():
            assert np.array_equal(u[i], plain_u[i])
            continue
        s = (u[i][nz] / plain_u[i][nz])[0]
        assert s in {0.5 ** j for j in range(HALVINGS + 1)}
        assert np.array_equal(u[i], s * plain_u[i])
        if s < 1:
            assert armijo(i, s) and not armijo(i, 2 * s)
        elif not armijo(i, 1.0):
            assert not any(armijo(i, 0.5 ** j) for j in range(HALVINGS + 1))


def test_defaults_turn_it_on_and_the_paper_off():
    scen, _ = _world32()
    assert scen.controller.line_search
    data = random_scenario(32)
    data["navigation"] = {"defaults": "paper"}
    paper = scenario_from_dict(data)
    assert not paper.controller.line_search
    nav = paper.with_k(4.0)
    assert paper.make_controller("favoured", nav).line_search is None
    assert paper.make_controller("whole-space", nav).line_search is None
    data["controller"] = {"line_search": True}  # a key given in the file wins
    assert scenario_from_dict(data).make_controller("favoured", nav).line_search is not None


@pytest.mark.parametrize("bad", [1, "yes", 0.0])
def test_line_search_must_be_a_boolean(bad):
    data = random_scenario(0)
    data["controller"] = {"line_search": bad}
    with pytest.raises(ScenarioError, match=r"controller\.line_search must be true or false"):
        scenario_from_dict(data)


@pytest.mark.parametrize("kwargs", [dict(dt=0.0), dict(dt=float("nan")),
                                    dict(dt=0.01, armijo=1.0), dict(dt=0.01, halvings=0)])
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(ScenarioError, match="line search"):
        LineSearch(**kwargs)
