"""Law (5) along any positively spanning set of half-directions: Proposition 1 and Corollary 1."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from controllers import (
    Argmax,
    FavouredController,
    HalfDirections,
    NavigationFunction,
    ScenarioError,
    Shaping,
    axes,
    body_gradient,
    cube_directions,
    random_world,
    rotation,
    scenario_from_dict,
    simulate,
    spanning_constant,
)
from controllers.scenario import read_toml

ROOT = Path(__file__).resolve().parents[2]
EPS = np.finfo(float).eps


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def spanning_set(rng):
    """A random positively spanning set: 4-30 random unit vectors, kept if kappa > 0.02."""
    while True:
        d = unit(rng.normal(size=(int(rng.integers(4, 31)), 3)))
        if spanning_constant(d) > 0.02:
            return d


def setup(seed):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    goal = np.r_[world.sample_free(rng, 1, margin=1e-3)[0], rng.uniform(-np.pi, np.pi)]
    nav = NavigationFunction(world, goal, float(rng.uniform(1, 8)), float(rng.uniform(1e-3, 0.05)))
    q = np.c_[world.sample_free(rng, 200), rng.uniform(-10, 10, 200)]
    u_max = 10 ** rng.uniform([-3, -3, -1], [-1, -1, 0.5])
    return rng, nav, q, u_max, 10 ** rng.uniform(-2, 1)


def scaled(ctrl):
    """Diag of S (v = S u), the speeds V_k and the score weights w_k of the theorem."""
    s = np.array([1.0, 1.0, ctrl.nav.heading_length]) if ctrl.argmax is Argmax.RATE \
        else np.ones(3)
    speeds = ctrl.table.speeds(s)
    return s, speeds, speeds if ctrl.argmax is Argmax.RATE else np.ones_like(speeds)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    argmax=st.sampled_from(list(Argmax)),
    shaping=st.sampled_from(list(Shaping)),
    given_speeds=st.booleans(),
    h=st.sampled_from([1.0, 1.5]),
)
def test_generalised_proposition_1(seed, argmax, shaping, given_speeds, h):
    rng, nav, q, u_max, a = setup(seed)
    d = spanning_set(rng)
    speeds = 10 ** rng.uniform(-3, -1, len(d)) if given_speeds else None
    ctrl = FavouredController(nav, u_max, a, argmax, shaping, h, HalfDirections(d, speeds))
    prev = rng.integers(-1, len(d), len(q))
    u, k = ctrl.commands(q, prev)
    s, V, w = scaled(ctrl)
    kappa = ctrl.directions.kappa
    # Scaled gradient g~ = S^-1 g of the descended V, and the chosen p~ = g~.d_k and speed |v|.
    gt = body_gradient(nav, q, shaping) / s
    pk = np.sum(gt * ctrl.directions.vectors[k], axis=1)
    speed = np.linalg.norm(u * s, axis=1)
    gn = np.linalg.norm(gt, axis=1)
    away = gn > 1e-9
    # Zero error: V' = g.u = -|v| |p~| < 0 wherever g != 0 (descent at every non-critical point).
    vdot0 = np.sum(gt * (u * s), axis=1)
    assert np.all(vdot0[away] < 0)
    # The |g|^2 bound: V' <= -(kappa w_min / h)^2 / w_k^2 * V_k |g~|^2 / (a + |g~|); the products
    # carry ~10 eps of rounding, hence the 1e-12 relative slack.
    bound0 = -(kappa * w.min() / (h * w[k])) ** 2 * V[k] * gn**2 / (a + gn)
    assert np.all(vdot0 <= bound0 * (1 - 1e-12))
    # Admissible errors: |e~(v)| <= c_k |v| with c_k < kappa w_min / (h w_k), any direction,
    # nonlinear in |v|. Then V' <= -|v||p~| (1 - h c_k w_k / (kappa w_min)) < 0.
    c = rng.uniform(0, 0.999, len(d)) * kappa * w.min() / (h * w)
    dirs = unit(rng.normal(size=(len(d), 3)))
    freq = rng.uniform(1, 1e3, len(d))
    e_scaled = (c[k] * speed * np.sin(freq[k] * speed * 1e3 + 1.0))[:, None] * dirs[k]
    vdot = np.sum(gt * (u * s + e_scaled), axis=1)
    bound = -speed * np.abs(pk) * (1 - h * c[k] * w[k] / (kappa * w.min()))
    slack = 1e-12 * speed * gn
    assert np.all(vdot <= bound + slack)
    assert np.all(vdot[away] < 0)
    # The same in the world frame, through R(theta) and nav.gradient, for V = phi.
    if shaping is Shaping.NONE:
        qdot = np.einsum("nij,nj->ni", rotation(q[:, 2]), u + e_scaled / s)
        assert np.all(np.sum(nav.gradient(q) * qdot, axis=1)[away] < 0)
    assert np.all(k[~away] == 0) and np.all(u[~away] == 0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), argmax=st.sampled_from(list(Argmax)),
       given_speeds=st.booleans())
def test_generalised_corollary_1(seed, argmax, given_speeds):
    rng, nav, q, u_max, a = setup(seed)
    d = spanning_set(rng)
    speeds = 10 ** rng.uniform(-3, -1, len(d)) if given_speeds else None
    ctrl = FavouredController(nav, u_max, a, argmax, directions=HalfDirections(d, speeds))
    u, k = ctrl.commands(q)
    s, V, _ = scaled(ctrl)
    # u is a multiple of n_k whose coefficient is u_k^max |p|/(a_k + |p|) <= u_k^max exactly
    # (x/(a + x) <= 1 after rounding); |v| = coefficient |S n_k| adds one rounding of a norm and
    # one of a product (3 eps relative), the per-axis box one product (1 eps).
    coef = np.max(np.abs(u), axis=1) / np.max(np.abs(ctrl.table.normals[k]), axis=1)
    assert np.all(coef <= ctrl.table.u_max[k] * (1 + 2 * EPS))
    assert np.all(np.linalg.norm(u * s, axis=1) <= V[k] * (1 + 4 * EPS))
    assert np.all(np.abs(u - (u[:, :1] / ctrl.table.normals[k][:, :1]) * ctrl.table.normals[k])
                  [ctrl.table.normals[k][:, 0] != 0] <= 1e-12 * np.abs(u).max())
    if not given_speeds:  # box rule: inside the per-axis limits
        assert np.all(np.abs(u) <= u_max * (1 + 2 * EPS))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), on_plane=st.booleans())
def test_sets_in_a_half_space_are_refused(seed, on_plane):
    rng = np.random.default_rng(seed)
    w = unit(rng.normal(size=3))
    d = unit(rng.normal(size=(int(rng.integers(1, 30)), 3)))
    d = np.where((d @ w < 0)[:, None], d - 2 * np.outer(d @ w, w), d)  # reflect into w.d >= 0
    if on_plane:  # some exactly on the boundary plane: still not spanning
        d[: len(d) // 2] -= np.outer(d[: len(d) // 2] @ w, w)
        d = d[np.linalg.norm(d, axis=1) > 1e-3]
    with pytest.raises(ScenarioError, match="do not positively span"):
        HalfDirections(d)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_kappa_against_linear_program_and_sampling(seed):
    rng = np.random.default_rng(seed)
    d = unit(rng.normal(size=(int(rng.integers(4, 12)), 3)))
    kappa = spanning_constant(d)
    # Positive spanning <=> some lambda >= 1 (any positive, scaled) has sum lambda_k d_k = 0,
    # given rank 3 (Davis 1954); an LP feasibility check independent of the hull.
    lp = linprog(np.zeros(len(d)), A_eq=d.T, b_eq=np.zeros(3), bounds=[(1, None)] * len(d))
    spans = lp.status == 0 and np.linalg.matrix_rank(d) == 3
    assert spans == (kappa > 1e-9)
    if spans:
        # kappa is the minimum over unit w of max_k w.d_k: no sampled w goes below it, and the
        # minimiser (a facet normal) is near some sample: 2e4 points on the sphere are ~0.025
        # rad apart and the support function of unit vectors is 1-Lipschitz.
        w = unit(rng.normal(size=(20000, 3)))
        sampled = np.max(w @ d.T, axis=1).min()
        assert kappa - 1e-12 <= sampled < kappa + 0.1


def test_known_kappas():
    # The octahedron's facets lie at 1/sqrt 3 from its centre.
    assert axes().kappa == pytest.approx(1 / np.sqrt(3), rel=1e-14)
    assert 0.88 < cube_directions().kappa < 0.89
    with pytest.raises(ScenarioError, match="positively span"):
        HalfDirections(np.eye(3))
    with pytest.raises(ScenarioError, match="positively span"):
        HalfDirections([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])  # flat
    with pytest.raises(ScenarioError, match="zero vector"):
        HalfDirections([[1, 0, 0], [0, 0, 0]])
    with pytest.raises(ScenarioError, match="'axes' is for"):
        HalfDirections(cube_directions().vectors, name="axes")


def eq5_reference(g, u_max, a_vec, rate, h, previous):
    """Eq. (5) written out per axis, the law as it was before direction sets."""
    n = len(g)
    score = np.abs(g) * (u_max if rate else 1.0)
    if previous is not None and h > 1.0:
        rows = np.flatnonzero(previous >= 0)
        score[rows, previous[rows]] *= h
    j = np.argmax(score, axis=1)
    u = np.zeros_like(g)
    gj = g[np.arange(n), j]
    u[np.arange(n), j] = -u_max[j] * gj / (a_vec[j] + np.abs(gj))
    return u, j


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), argmax=st.sampled_from(list(Argmax)),
       shaping=st.sampled_from(list(Shaping)), h=st.sampled_from([1.0, 1.7]))
def test_axis_set_is_eq5_bit_for_bit(seed, argmax, shaping, h):
    rng, nav, q, u_max, a = setup(seed)
    q = np.r_[q, nav.goal[None]]  # a critical point too
    prev = rng.integers(-1, 3, len(q))
    ctrl = FavouredController(nav, u_max, a, argmax, shaping, h)
    scale = np.array([1.0, 1.0, nav.heading_length]) if argmax is Argmax.RATE else np.ones(3)
    g = body_gradient(nav, q, shaping)
    for p in (None, prev):
        u, j = ctrl.commands(q, p)
        ru, rj = eq5_reference(g, u_max, a * scale, argmax is Argmax.RATE, h, p)
        np.testing.assert_array_equal(j, rj)
        np.testing.assert_array_equal(u.view(np.int64), ru.view(np.int64))  # signed zeros too


def scenario_data(directions):
    data = read_toml(ROOT / "scenarios" / "paper_sim.toml")
    data.pop("physics")
    data["controller"]["directions"] = directions
    return data


def test_scenario_directions():
    assert scenario_from_dict(scenario_data("axes")).make_controller("favoured").directions.is_axes
    cube = [list(v) for v in cube_directions().vectors * 2.0]  # normalised by the law
    ctrl = scenario_from_dict(scenario_data(cube)).make_controller("favoured")
    np.testing.assert_allclose(ctrl.directions.vectors, cube_directions().vectors, atol=1e-15)
    # "physics" loads (the axes stand in for the check), but the set itself must come from
    # the caller: controllers alone cannot make the law.
    with pytest.raises(ScenarioError, match="which only stickslip_mj reads"):
        scenario_from_dict(scenario_data("physics")).make_controller("favoured")
    for bad, msg in [("diagonals", "must be 'axes'"),
                     ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "positively span"),
                     ([[1, 0, 0], [0, 1, float("inf")]], r"directions\[1\] must be 3 finite"),
                     ([[1, 0, 0], [0, True, 0]], r"directions\[1\]"), (1.0, "list of 3-vectors")]:
        with pytest.raises(ScenarioError, match=msg):
            scenario_from_dict(scenario_data(bad))
    # "physics" is accepted once the caller provides the set.
    scen = scenario_from_dict(scenario_data("axes"))
    scen = dataclasses.replace(scen, controller=dataclasses.replace(scen.controller,
                                                                    directions="physics"))
    ctrl = scen.make_controller("favoured", physics_directions=cube_directions())
    assert len(ctrl.directions) == 26


def test_general_set_in_the_kinematic_loop():
    scen = scenario_from_dict(scenario_data("axes"))
    nav = scen.navigation_function()
    ctrl = scen.make_controller("favoured", nav)
    cube = dataclasses.replace(ctrl, directions=cube_directions(), hysteresis=1.5)
    res = simulate(scen.world, nav, cube, None, q0=scen.start, dt=0.01, t_end=2.0)
    assert np.all((res.direction >= 0) & (res.direction < 26))
    # Each held command is along its reported direction: v = S u parallel to d_k, positively.
    v = res.u * np.array([1.0, 1.0, nav.heading_length])
    dk = cube.directions.vectors[res.direction]
    moving = np.linalg.norm(v, axis=1) > 0
    cos = np.sum(v * dk, axis=1)[moving] / np.linalg.norm(v[moving], axis=1)
    assert np.all(cos > 1 - 1e-12) and moving.sum() > 150
    assert np.all(np.diff(nav.value(res.pose)) < 0)  # no error, small steps: phi decreases
