"""Navigation-function properties: range, boundary, goal, gradient, stability, the k check."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import Disc, NavigationFunction, SphereWorld, check_k, choose_k, random_world
from stickslip_mj.closed_loop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCEN = load_scenario(ROOT / "scenarios" / "paper_sim.toml")
EPS = np.finfo(float).eps


def reference_terms(nav, q):
    """gamma and beta from the documented formulas, written out independently (normalised)."""
    w = nav.world
    rho = w.free_radius
    c0 = np.asarray(w.workspace.center)
    p = (q[:, :2] - c0) / rho
    g = (nav.goal[:2] - c0) / rho
    gamma = np.sum((p - g) ** 2, 1) + (nav.heading_length / rho) ** 2 * 2 * (
        1 - np.cos(q[:, 2] - nav.goal[2])
    )
    beta = 1 - np.sum(p**2, 1)
    for ob, r in zip(w.obstacles, w.inflated_radii, strict=True):
        beta = beta * (np.sum((p - (np.asarray(ob.center) - c0) / rho) ** 2, 1) - (r / rho) ** 2)
    return gamma, beta


def free_poses(world, rng, n, margin=0.0):
    return np.c_[world.sample_free(rng, n, margin=margin), rng.uniform(-10, 10, n)]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.sampled_from([1.0, 2.0, 3.5, 6.0]))
def test_value_matches_the_formula_and_lies_in_unit_interval(seed, k):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    goal = free_poses(world, rng, 1, margin=1e-3)[0]
    nav = NavigationFunction(world, goal, k)
    q = free_poses(world, rng, 200)
    phi = nav.value(q)
    gamma, beta = reference_terms(nav, q)
    # Direct formula is fine at these k (no overflow); both sides carry O(k * 10 eps) relative
    # rounding from a handful of products and one power, far below 1e-12.
    np.testing.assert_allclose(phi, gamma / (gamma**k + beta) ** (1 / k), rtol=1e-12, atol=0)
    assert np.all((phi >= 0) & (phi <= 1))
    assert np.all(phi > 0)  # zero only at the goal
    assert nav.value(goal) == 0.0
    np.testing.assert_array_equal(nav.gradient(goal), np.zeros(3))


def test_value_is_one_on_and_beyond_every_boundary_and_tends_to_one_inside():
    nav = SCEN.navigation_function()
    w = nav.world
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.c_[np.cos(ang), np.sin(ang)]
    for delta in (0.0, 1e-4):  # on the inflated boundary and just beyond it
        pts = [np.asarray(w.workspace.center) + (w.free_radius + delta) * ring]
        pts += [np.asarray(ob.center) + (r - delta) * ring
                for ob, r in zip(w.obstacles, w.inflated_radii, strict=True)]
        q = np.c_[np.concatenate(pts), np.zeros(len(ang) * 4)]
        beta = reference_terms(nav, q)[1]
        outside = beta <= 0
        np.testing.assert_array_equal(nav.value(q[outside]), 1.0)
        np.testing.assert_array_equal(nav.gradient(q[outside]), 0.0)
    # Inside, at delta = 1e-9 m from an obstacle: by Bernoulli (1 + x)^(-1/k) >= 1 - x/k with
    # x = beta / gamma^k, so 0 <= 1 - phi <= beta / (k gamma^k) (plus rounding, 4 eps).
    c = np.asarray(w.obstacles[0].center)
    q = np.c_[c + (w.inflated_radii[0] + 1e-9) * ring, np.zeros(len(ang))]
    gamma, beta = reference_terms(nav, q)
    gap = 1 - nav.value(q)
    assert np.all(gap >= -4 * EPS)
    assert np.all(gap <= beta / (nav.k * gamma**nav.k) + 4 * EPS)


@pytest.mark.parametrize("k", [1.0, 3.0, 10.0, 100.0, 1000.0])
def test_no_overflow_or_nan_near_boundaries_far_away_or_at_goal(k):
    # pytest turns numpy's RuntimeWarnings (overflow, invalid, divide) into failures.
    nav = SCEN.navigation_function().with_k(k)
    w = nav.world
    far = -nav.goal[:2] / max(np.linalg.norm(nav.goal[:2]), 1e-300) * (w.free_radius - 1e-13)
    if not np.all(np.isfinite(far)) or np.linalg.norm(nav.goal[:2]) == 0:
        far = np.array([0.0, -(w.free_radius - 1e-13)])
    c = np.asarray(w.obstacles[0].center)
    q = np.array(
        [
            [*far, np.pi],  # 1e-13 m inside the boundary, heading opposite
            [c[0], c[1] + w.inflated_radii[0] + 1e-13, 3.0],  # 1e-13 m from an obstacle
            [*nav.goal[:2], nav.goal[2] + np.pi],
            nav.goal,
            [*nav.goal[:2] + 1e-300, nav.goal[2]],
        ]
    )
    phi, grad = nav.value_and_gradient(q)
    assert np.all(np.isfinite(phi)) and np.all(np.isfinite(grad))
    assert np.all((phi >= 0) & (phi <= 1))


def fd_gradient(nav, q, h):
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        cols.append((nav.value(q + e) - nav.value(q - e)) / (2 * h))
    return np.stack(cols, 1)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.sampled_from([1.0, 2.0, 4.0, 8.0]))
def test_gradient_matches_central_differences(seed, k):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    nav = NavigationFunction(world, free_poses(world, rng, 1, margin=1e-3)[0], k)
    q = free_poses(world, rng, 100, margin=5e-4)
    g = nav.gradient(q)
    h = 1e-6  # m and rad; 2h is still 250x below the smallest clearance kept (0.5 mm)
    d1, d2 = fd_gradient(nav, q, h), fd_gradient(nav, q, 2 * h)
    # Central differences err by C h^2 (truncation) + ~eps |phi| / h (rounding). D(2h) errs by
    # 4 C h^2, so |D(h) - D(2h)| ~ 3 C h^2 bounds the truncation error of D(h) by a factor 3.
    # phi <= 1 and is computed to ~10 eps, so rounding is below 20 eps / h.
    tol = np.abs(d1 - d2) + 20 * EPS / h
    assert np.all(np.abs(g - d1) <= tol)
    # Not vacuous: the tolerance is far below the gradient itself.
    assert np.median(np.max(tol, 1) / np.linalg.norm(g, axis=1)) < 1e-4


def test_batch_equals_single_calls_and_theta_is_periodic():
    nav = SCEN.navigation_function()
    rng = np.random.default_rng(1)
    q = free_poses(nav.world, rng, 50)
    phi, grad = nav.value_and_gradient(q)
    for i in range(len(q)):
        p1, g1 = nav.value_and_gradient(q[i])
        assert p1 == phi[i]
        np.testing.assert_array_equal(g1, grad[i])
    shifted = q + np.array([0, 0, 2 * np.pi])
    # cos(theta + 2 pi) differs from cos(theta) by the rounding of theta + 2 pi (|theta| <= 10+2pi
    # so ~ 2 eps * 16); phi depends on 1 - cos with weight (L/rho)^2 < 1: relative change < 1e-13.
    np.testing.assert_allclose(nav.value(shifted), phi, rtol=1e-13)


def test_unit_of_length_does_not_matter():
    w = SCEN.world
    lam = 1000.0  # metres -> millimetres
    w2 = SphereWorld(
        Disc(tuple(np.asarray(w.workspace.center) * lam), w.workspace.radius * lam),
        tuple(Disc(tuple(np.asarray(o.center) * lam), o.radius * lam) for o in w.obstacles),
        w.robot_radius * lam,
    )
    nav = SCEN.navigation_function()
    nav2 = NavigationFunction(w2, nav.goal * [lam, lam, 1], nav.k, nav.heading_length * lam)
    q = free_poses(w, np.random.default_rng(2), 100)
    # Same normalised inputs up to the rounding of the scaling (a few eps): rtol 1e-12.
    np.testing.assert_allclose(nav2.value(q * [lam, lam, 1]), nav.value(q), rtol=1e-12)


def test_goal_hessian_matches_second_differences():
    nav = SCEN.navigation_function()
    h = 1e-6
    hess = nav.goal_hessian()
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        # phi(goal)=0 and phi = (1/2) H_ii h^2 + O(h^4): 2 phi(h)/h^2 = H_ii (1 + O(h^2 / rho^2)).
        est = (nav.value(nav.goal + e) + nav.value(nav.goal - e)) / h**2
        assert est == pytest.approx(hess[i], rel=1e-6)


def test_k_check_on_paper_scenario():
    nav = SCEN.navigation_function()
    bad = check_k(nav.with_k(2.0))
    assert not bad.ok and len(bad.spurious_minima) == 3
    for x, y in bad.spurious_minima:  # each is a real minimum: every nearby point is higher
        ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.c_[x + 2e-4 * np.cos(ang), y + 2e-4 * np.sin(ang), np.full(16, nav.goal[2])]
        assert np.all(nav.with_k(2.0).value(ring) > nav.with_k(2.0).value(np.array([x, y, 0.0])))
    good = check_k(nav)
    assert good.ok and good.k == 4.0 and good.spurious_minima == ()
    assert good.n_samples > 30_000 and good.spacing_m < 5e-4  # dense: 0.31 mm spacing
    chosen, found = choose_k(nav.with_k(1.0))
    # With the 14 mm robot the gaps are narrower: k = 3 still leaves a minimum, 4 is the first
    # that passes (the scenario uses 4).
    assert found.ok and chosen.k == 4.0 and found.tried == (1.0, 2.0, 3.0, 4.0)


def test_heading_term_is_smooth_at_pi():
    nav = SCEN.navigation_function()
    q = np.array([0.01, 0.01, nav.goal[2] + math.pi])
    # 1 - cos has zero slope at pi: the theta gradient vanishes there (no wrap kink).
    assert abs(nav.gradient(q)[2]) < 1e-14
