"""The kinematic simulation: exact steps, determinism, error model, convergence from many starts."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize

from controllers import (
    REACH_DISTANCE,
    Disc,
    FavouredController,
    NavigationFunction,
    NoError,
    PaperError,
    a_for_period,
    choose_k,
    mixing,
    random_world,
    se2_step,
    simulate,
    simulate_batch,
)
from controllers.world import SphereWorld
from stickslip_mj.closed_loop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCEN = load_scenario(ROOT / "scenarios" / "paper_sim.toml")
NAV = SCEN.navigation_function()
EPS = np.finfo(float).eps


def test_se2_step_is_the_exact_flow():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (100, 3))
    tw = rng.uniform(-1, 1, (100, 3))
    tw[:10, 2] = 0.0  # pure translation
    tw[10:20, 2] = 1e-12  # the small-angle branch must agree with the zero-rotation limit
    h = 0.3
    # The flow of a constant body twist is a one-parameter group: two half steps = one step,
    # exactly up to rounding (a few eps on O(1) numbers).
    two = se2_step(se2_step(q, tw, h / 2), tw, h / 2)
    np.testing.assert_allclose(two, se2_step(q, tw, h), rtol=0, atol=1e-14)
    # Circle closed form: a twist (v, 0, w) turns on a circle of radius v/w about a fixed centre.
    v, w = 0.5, 0.8
    q0 = np.zeros((1, 3))
    q1 = se2_step(q0, np.array([[v, 0.0, w]]), h)[0]
    expect = [v / w * math.sin(w * h), v / w * (1 - math.cos(w * h)), w * h]
    np.testing.assert_allclose(q1, expect, rtol=0, atol=1e-15)
    # Against 0-rotation from the same poses: difference is O(w h * v h) = 1e-12 * 0.09 here.
    flat = tw[10:20].copy()
    flat[:, 2] = 0.0
    np.testing.assert_allclose(se2_step(q[10:20], flat, h), se2_step(q[10:20], tw[10:20], h),
                               rtol=0, atol=1e-12)


def test_se2_step_one_is_se2_step_for_one_pose():
    from controllers.se2 import se2_step_one

    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (50, 3))
    tw = rng.uniform(-1, 1, (50, 3))
    tw[:5, 2] = 0.0  # the zero-rotation branch
    h = 0.3
    one = np.array([se2_step_one(*qi, *ti, h) for qi, ti in zip(q, tw, strict=True)])
    # The same closed form, sin(phi)/phi written with math.sin instead of np.sinc: O(1) numbers
    # agree to a few eps (the differences are rounding, 1e-14 leaves ~50 eps).
    np.testing.assert_allclose(one, se2_step(q, tw, h), rtol=0, atol=1e-14)


def run(kind, seed=0, t_end=30.0, error=None):
    return simulate(SCEN.world, NAV, SCEN.make_controller(kind, NAV),
                    SCEN.error_model() if error is None else error,
                    q0=SCEN.start, dt=SCEN.controller.dt, t_end=t_end, seed=seed)


def test_same_seed_bit_identical_other_seed_differs():
    a, b, c = run("whole-space", 3, 5.0), run("whole-space", 3, 5.0), run("whole-space", 4, 5.0)
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.pose, c.pose)


def test_result_shapes_and_switching():
    r = run("favoured", t_end=5.0)
    n = len(r.t)
    assert r.pose.shape == r.u.shape == r.error.shape == (n, 3) and r.direction.shape == (n,)
    np.testing.assert_allclose(np.diff(r.t), SCEN.controller.dt, rtol=1e-9)
    # Model (2): exactly the chosen favoured component is non-zero (or none at a critical point).
    nz = r.u != 0
    assert np.all(nz.sum(1) <= 1)
    rows = np.flatnonzero(nz.any(1))
    assert np.all(np.argmax(nz[rows], 1) == r.direction[rows])
    # The law switches between axes during the run (it is a switching controller).
    assert len(np.unique(r.direction)) >= 2


def test_paper_section_iv_behaviour():
    fav, whole = run("favoured"), run("whole-space")
    for r in (fav, whole):
        assert not r.collided and r.min_clearance_m > 0 and r.time_to_100um_s is not None
    # Favoured: the error vanishes along the axes (mixing 0), so it converges past 1e-10 m.
    assert fav.final_distance_m < 1e-10
    # Whole space: the mixed-direction floor keeps it dithering near the goal (Fig. 6a).
    tail = whole.distance[whole.t > 20]
    assert tail.min() > 1e-10 and tail.max() < REACH_DISTANCE


def test_error_model_statistics():
    u_max = np.array([0.01, 0.01, 0.5])
    model = PaperError(u_max, c_fav=0.1, c_mix=0.6, floor=0.0)
    rng = np.random.default_rng(7)
    n = 20_000
    for u, mix in ((np.array([0.005, 0, 0]), 0.0), (u_max * 0.5 / math.sqrt(3) * [1, 1, 1], 1.0)):
        assert mixing(u[None] / u_max)[0] == pytest.approx(mix, abs=1e-12)
        e = model.sample(np.tile(u, (n, 1)), rng)
        norm = np.linalg.norm(e / u_max, axis=1)
        mean = 0.5 * (0.1 + 0.6 * mix)
        # |N(mean, mean/3)| has mean ~ mean (folding below 0 has probability 1e-3, shifting the
        # mean by < 1e-4 mean); the sample mean's std is (mean/3)/sqrt(n): 5 sigma tolerance.
        assert norm.mean() == pytest.approx(mean, abs=5 * mean / 3 / math.sqrt(n) + 1e-4 * mean)
        assert norm.std() == pytest.approx(mean / 3, rel=0.05)  # std of a std: ~1/sqrt(2n)=0.5%
        # Uniform direction: mean unit vector is 0 with std 1/sqrt(3n) per component.
        unit = e / u_max / norm[:, None]
        assert np.all(np.abs(unit.mean(0)) < 5 / math.sqrt(3 * n))
    np.testing.assert_array_equal(model.sample(np.zeros((3, 3)), rng), 0.0)


def test_callable_error_and_none_are_accepted():
    a = run("favoured", t_end=2.0, error=NoError())
    b = simulate(SCEN.world, NAV, SCEN.make_controller("favoured", NAV), lambda u: 0 * u,
                 q0=SCEN.start, dt=0.01, t_end=2.0)
    c = simulate(SCEN.world, NAV, SCEN.make_controller("favoured", NAV), None,
                 q0=SCEN.start, dt=0.01, t_end=2.0)
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.pose, c.pose)


class Straight:
    """Drives +x at 10 mm/s whatever the pose (to hit something)."""

    def commands(self, q, previous=None):
        u = np.zeros_like(q)
        u[:, 0] = 0.01
        return u, np.zeros(len(q), dtype=int)


def test_collision_is_detected_and_stops_the_run():
    q0 = np.array([0.0, 0.0, 0.0])  # +x along y = 0 runs into obstacle 2
    r = simulate(SCEN.world, NAV, Straight(), None, q0=q0, dt=0.01, t_end=10.0)
    assert r.collided and r.min_clearance_m <= 0
    # Obstacle 2: centre (cx, -12 mm), inflated radius R; contact at x = cx - sqrt(R^2 -
    # 12^2) mm, reached at 1e-2 m/s; the run stops at the first sample at or after it.
    cx, cy = SCEN.world.obstacles[2].center
    big = SCEN.world.inflated_radii[2]
    t_hit = (cx - math.sqrt(big**2 - cy**2)) / 0.01
    assert t_hit <= r.t[-1] < t_hit + 0.01 + 1e-9
    assert np.all(r.clearance[:-1] > 0)


def assert_at_saddle(nav, q, typical):
    """A stuck run sits by a saddle: a critical point (gradient ~ 0) lies within 1 mm, and the
    Hessian there (central differences of the analytic gradient, O(h^2) accurate) has
    eigenvalues of both signs, so it is not a minimum."""
    crit = optimize.root(nav.gradient, q, tol=1e-14).x
    assert np.linalg.norm(crit[:2] - q[:2]) < 1e-3
    assert np.linalg.norm(nav.gradient(crit)) < 1e-6 * typical
    h = 1e-6
    hess = np.stack([(nav.gradient(crit + h * e) - nav.gradient(crit - h * e)) / (2 * h)
                     for e in np.eye(3)])
    eig = np.linalg.eigvalsh((hess + hess.T) / 2)
    assert eig.min() < 0 < eig.max()


def test_start_on_the_stable_manifold_ends_at_the_saddle():
    # Mirror symmetry about y = 0 with theta = theta_goal = 0: g_y = 0 exactly, so the run stays
    # on the axis and stops at the saddle behind the obstacle (a measure-zero start set).
    world = SphereWorld(Disc((0.0, 0.0), 0.06), (Disc((0.0, 0.0), 0.005),), 0.012)
    nav = NavigationFunction(world, np.array([-0.03, 0.0, 0.0]), 3.0)
    ctrl = FavouredController(nav, [0.01, 0.01, 0.5], a_for_period(nav, [0.01, 0.01, 0.5], 0.01))
    res = simulate(world, nav, ctrl, None, q0=np.array([0.035, 0.0, 0.0]), dt=0.01, t_end=30.0)
    assert np.all(res.pose[:, 1] == 0.0) and not res.collided
    assert res.final_distance_m > 0.03  # still behind the obstacle
    typical = np.linalg.norm(nav.gradient(np.array([0.035, 0.02, 0.0])))
    assert_at_saddle(nav, res.pose[-1], typical)


def time_bound(world, ctrl, tol):
    """Time for the favoured law to reach the goal from anywhere (comment derives it).

    Far from the goal the -log(1 - phi) shaping keeps |g| >> a, so |u_j| ~ u_j^max. A path round
    the obstacles is no longer than a diameter plus half the circumference of each inflated
    obstacle, L = 2 rho + pi sum r_i; moving one axis at a time lengthens it by at most sqrt(2)
    (l1 vs l2). Turning takes at most pi / u_theta^max. In the linear zone each axis decays at
    lambda_i >= min lambda (goal_rates) but only one moves at a time: at most 3 ln(rho/tol)/lambda.
    """
    rho = world.free_radius
    length = 2 * rho + math.pi * world.inflated_radii.sum()
    u = ctrl.u_max
    lam = ctrl.goal_rates().min()
    return math.sqrt(2) * length / u[:2].min() + math.pi / u[2] + 3 * math.log(rho / tol) / lam


@pytest.mark.slow
def test_many_random_starts_converge_without_collision():
    u_max = np.array([0.01, 0.01, 0.5])
    # At dt = 0.01 s a few runs fall into a sampled-data 2-cycle: one body axis keeps winning the
    # argmax and each 0.1 mm step overshoots the minimum of phi along that axis (docs). Steps of
    # u_max dt = 20 um resolve the narrow valleys of these worlds.
    dt = 0.002
    total = reached = 0
    for seed in range(5):
        rng = np.random.default_rng(seed)
        world = random_world(rng)
        goal = np.r_[world.sample_free(rng, 1, margin=1e-3)[0], rng.uniform(-np.pi, np.pi)]
        nav, found = choose_k(NavigationFunction(world, goal, 2.0), resolution=201)
        assert found.ok
        a = a_for_period(nav, u_max, dt, target=1.0)  # no overshoot at the goal (docs)
        ctrl = FavouredController(nav, u_max, a, shaping="log")
        q0 = np.c_[world.sample_free(rng, 48, margin=1e-4), rng.uniform(-np.pi, np.pi, 48)]
        t_end = time_bound(world, ctrl, REACH_DISTANCE)
        res = simulate_batch(world, nav, ctrl, q0=q0, dt=dt, t_end=t_end)
        assert not res.collided.any() and np.all(res.min_clearance > 0)
        total += len(q0)
        reached += res.reached.sum()
        typical = np.median(np.linalg.norm(nav.gradient(q0), axis=1))
        for q in res.q_final[~res.reached]:
            assert_at_saddle(nav, q, typical)
    assert total >= 200
    print(f"reached {reached} of {total}")
    assert reached >= 0.98 * total


def test_a_run_stopped_at_arrival_is_the_full_run_cut_there():
    # paper_sim's whole-space run arrives at 4.45 s; 5 s covers it. The stopped run must end at
    # the first sample within the distance and agree with the full run up to there, bit for bit
    # (same draws in the same order), with the same time to 100 um.
    nav = SCEN.navigation_function()
    ctrl = SCEN.make_controller("whole-space", nav)
    run = dict(q0=SCEN.start, dt=SCEN.controller.dt, t_end=5.0, seed=0)
    full = simulate(SCEN.world, nav, ctrl, SCEN.error_model(), **run)
    cut = simulate(SCEN.world, nav, ctrl, SCEN.error_model(), stop_distance=REACH_DISTANCE, **run)
    assert full.time_to_100um_s is not None and cut.time_to_100um_s == full.time_to_100um_s
    assert cut.t[-1] == full.time_to_100um_s and cut.distance[-1] <= REACH_DISTANCE
    n = len(cut.t)
    np.testing.assert_array_equal(cut.pose, full.pose[:n])
    np.testing.assert_array_equal(cut.u, full.u[:n])
