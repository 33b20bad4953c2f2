"""Several robots: the stacked navigation function, the central laws, the kinematic simulation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import (
    REACH_DISTANCE,
    Disc,
    FavouredController,
    FunctionError,
    MultiRobotWorld,
    NavigationFunction,
    PaperError,
    ScenarioError,
    SphereWorld,
    TeamNavigationFunction,
    WholeSpaceController,
    check_k_multi,
    choose_k_multi,
    random_world,
    rotation,
    simulate_multi,
)

EPS = np.finfo(float).eps
U_MAX = np.array([0.01, 0.01, 0.5])


def random_team(rng, n, *, n_obstacles=2, margin=0.003):
    """A 60 mm world with ``n`` robots of radius 5-8 mm, a start and a goal configuration.

    Inflated obstacles keep a gap of the largest robot's diameter between each other and to the
    boundary, so every robot fits through every gap; starts and goals keep ``margin`` (m) to
    everything, robots included.
    """
    radii = tuple(rng.uniform(0.005, 0.008, n))
    base = random_world(
        rng, n_obstacles=n_obstacles, workspace_radius=0.06, robot_radius=max(radii),
        obstacle_radius=(0.003, 0.006), min_gap=2 * max(radii),
    )
    world = MultiRobotWorld(base.workspace, base.obstacles, radii)
    pos = world.sample_free(rng, 2, margin=margin)
    q = np.concatenate([pos, rng.uniform(-np.pi, np.pi, (2, n, 1))], axis=2)
    return world, q[0], q[1]


def poses(world, rng, m, margin):
    pos = world.sample_free(rng, m, margin=margin)
    return np.concatenate([pos, rng.uniform(-10, 10, (m, world.n_robots, 1))], axis=2)


def swap_world():
    """Three 12 mm robots 120 degrees apart on a 40 mm ring in a 60 mm disc, each going to the
    opposite point through the middle; the layout is exactly mirror-symmetric about x = 0."""
    world = MultiRobotWorld(Disc((0.0, 0.0), 0.06), (), (0.012,) * 3)
    c = 0.04 * math.cos(math.radians(30))
    start = np.array([[0.0, 0.04, 0.0], [-c, -0.02, 0.0], [c, -0.02, 0.0]])
    goal = start * np.array([-1.0, -1.0, 1.0])
    return world, start, goal


# -- the function ------------------------------------------------------------------------------


def fd_gradient(nav, q, h):
    """Central differences of phi where phi < 1/2, and of -(1 - phi) elsewhere: 1 - phi comes
    from -expm1(log phi) with its own relative precision, which resolves the flat plateau."""
    near = (nav.value(q) < 0.5)[:, None]
    out = np.zeros_like(q)
    for i in range(q.shape[1]):
        for d in range(3):
            e = np.zeros_like(q)
            e[:, i, d] = h
            lp, lm = nav.log_value(q + e), nav.log_value(q - e)
            of_phi = (np.exp(lp) - np.exp(lm)) / (2 * h)
            of_gap = (np.expm1(lp) - np.expm1(lm)) / (2 * h)  # -(1 - phi+) + (1 - phi-)
            out[:, i, d] = np.where(near[:, 0], of_phi, of_gap)
    return out


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 3, 4]),
       k=st.sampled_from([1.0, 3.0, 8.0]))
def test_gradient_matches_central_differences(seed, n, k):
    rng = np.random.default_rng(seed)
    world, _, goal = random_team(rng, n, n_obstacles=1)
    nav = TeamNavigationFunction(world, goal, k)
    q = poses(world, rng, 40, margin=5e-4)
    g = nav.gradient(q)
    # h = 1e-6 m and rad: 2h is 250x below the smallest gap kept (0.5 mm), so every stencil stays
    # in the free set, where phi is smooth. Central differences err by C h^2 (truncation, C from
    # the third derivative) plus ~eps |f| / h (rounding of the differenced f). D(2h) errs by
    # 4 C h^2, so |D(h) - D(2h)| ~ 3 C h^2 bounds the truncation of D(h) with a factor 3 to
    # spare. f is phi or 1 - phi, whichever is below 1/2, each computed to ~10 eps relative,
    # so rounding stays below 20 eps min(phi, 1 - phi) / h.
    h = 1e-6
    d1, d2 = fd_gradient(nav, q, h), fd_gradient(nav, q, 2 * h)
    phi = nav.value(q)
    small = np.minimum(phi, -np.expm1(nav.log_value(q)))[:, None, None]
    tol = np.abs(d1 - d2) + 20 * EPS * small / h
    assert np.all(np.abs(g - d1) <= tol)
    # Not vacuous: the tolerance is far below the gradient itself.
    norms = np.linalg.norm(g.reshape(len(q), -1), axis=1)
    assert np.median(np.max(tol.reshape(len(q), -1), axis=1) / norms) < 1e-4


def reference_single(nav, q):
    """gamma, beta and the goal-term size of the single-robot formula, written out (normalised)."""
    w = nav.world
    rho = w.free_radius
    c0 = np.asarray(w.workspace.center)
    p = (q[:, :2] - c0) / rho
    dp = p - (nav.goal[:2] - c0) / rho
    h2 = (nav.heading_length / rho) ** 2
    gamma = np.sum(dp**2, 1) + h2 * 2 * (1 - np.cos(q[:, 2] - nav.goal[2]))
    beta = 1 - np.sum(p**2, 1)
    for ob, r in zip(w.obstacles, w.inflated_radii, strict=True):
        beta = beta * (np.sum((p - (np.asarray(ob.center) - c0) / rho) ** 2, 1) - (r / rho) ** 2)
    dgamma = np.c_[2 * dp / rho, 2 * h2 * np.sin(q[:, 2] - nav.goal[2])]
    k = nav.k
    goal_term = beta / (gamma**k + beta) ** (1 + 1 / k) * np.linalg.norm(dgamma, axis=1)
    return gamma, goal_term


def test_single_robot_is_the_navigation_function():
    for seed in range(6):
        rng = np.random.default_rng(seed)
        base = random_world(rng, robot_radius=0.008)
        goal = np.r_[base.sample_free(rng, 1, margin=1e-3)[0], rng.uniform(-3, 3)]
        q = np.c_[base.sample_free(rng, 300), rng.uniform(-10, 10, 300)]
        for k in (1.0, 4.0, 12.0):
            nav = NavigationFunction(base, goal, k)
            multi = TeamNavigationFunction(
                MultiRobotWorld(base.workspace, base.obstacles, (0.008,)), goal[None], k
            )
            phi, grad = nav.value_and_gradient(q)
            mphi, mgrad = multi.value_and_gradient(q[:, None, :])
            gamma, goal_term = reference_single(nav, q)
            # Same terms in the same order; only log phi is formed differently (the single form
            # subtracts two logs of size ~|log gamma|, each rounded to ~2 eps of itself), so
            # |d log phi| <= 4 eps (1 + |log gamma|), which is phi's relative difference.
            dlog = 4 * EPS * (1 + np.abs(np.log(gamma)))
            assert np.all(np.abs(mphi - phi) <= dlog * phi)
            # phi enters the gradient once, in the obstacle term t_b = grad - t_goal, so
            # |t_b| <= |grad| + |t_goal|; the sums over the F = 1 + M factors add F eps.
            f = 1 + len(base.obstacles)
            tol = (dlog + 4 * f * EPS) * (np.linalg.norm(grad, axis=1) + 2 * goal_term)
            assert np.all(np.linalg.norm(mgrad[:, 0] - grad, axis=1) <= tol)
            np.testing.assert_allclose(multi.goal_hessian()[0], nav.goal_hessian(), rtol=1e-14)


def test_team_of_one_is_the_one_robot_kernel_bit_for_bit():
    """One kernel: a team of one robot evaluates the one robot's terms exactly.

    The two views differ only in the plateau of ``log_phi_from_parts`` (the one robot keeps
    PLATEAU for the shipped runs' bits, the team the exact form); with the one robot's plateau
    the team's frame gives the one robot's log phi, gradient and goal Hessian bit for bit.
    """
    from controllers.navigation import PLATEAU, evaluate

    for seed in range(3):
        rng = np.random.default_rng(seed)
        base = random_world(rng, robot_radius=0.008)
        goal = np.r_[base.sample_free(rng, 1, margin=1e-3)[0], rng.uniform(-3, 3)]
        q = np.c_[base.sample_free(rng, 200), rng.uniform(-10, 10, 200)]
        q = np.concatenate([q, [[0.0, 0.0, 0.0], [0.07, 0.0, 0.0]]])  # and two outside
        for k in (1.0, 4.0, 12.0):
            nav = NavigationFunction(base, goal, k)
            team = TeamNavigationFunction(
                MultiRobotWorld(base.workspace, base.obstacles, (0.008,)), goal[None], k)
            log_phi, grad = nav.log_value_and_gradient(q)
            t_log, t_grad = evaluate(team._frame, q[:, None], k, True, plateau=PLATEAU)
            np.testing.assert_array_equal(t_log, log_phi)
            np.testing.assert_array_equal(t_grad[:, 0], grad)
            np.testing.assert_array_equal(team.goal_hessian()[0], nav.goal_hessian())


def test_phi_is_one_where_robots_touch_and_labels_do_not_matter():
    rng = np.random.default_rng(3)
    world, _, goal = random_team(rng, 3)
    nav = TeamNavigationFunction(world, goal, 4.0)
    q = poses(world, rng, 50, margin=1e-3)
    # Put robot 1 on (and 1 um beyond) the contact circle of robot 0: a pair factor <= 0.
    ang = rng.uniform(0, 2 * np.pi, 50)
    touch = q.copy()
    for delta in (0.0, 1e-6):
        reach = world.contact_distances[0] - delta
        touch[:, 1, :2] = q[:, 0, :2] + reach * np.c_[np.cos(ang), np.sin(ang)]
        # The pair factor as documented (normalised); on the circle its sign is rounding's.
        rho, c0 = world.free_radius, np.asarray(world.workspace.center)
        pn = (touch[..., :2] - c0) / rho
        factor = np.sum((pn[:, 0] - pn[:, 1]) ** 2, 1) - (world.contact_distances[0] / rho) ** 2
        bad = factor <= 0
        assert bad.sum() > 10
        np.testing.assert_array_equal(nav.value(touch[bad]), 1.0)
        np.testing.assert_array_equal(nav.gradient(touch[bad]), 0.0)
    phi, grad = nav.value_and_gradient(q)
    assert np.all((phi > 0) & (phi < 1))
    # Relabelling robots (their radii, goals and poses together) changes nothing but the order;
    # the factors multiply in another order: a few eps relative.
    perm = np.array([2, 0, 1])
    other = MultiRobotWorld(world.workspace, world.obstacles, tuple(np.array(world.radii)[perm]))
    pnav = TeamNavigationFunction(other, goal[perm], 4.0)
    pphi, pgrad = pnav.value_and_gradient(q[:, perm])
    np.testing.assert_allclose(pphi, phi, rtol=1e-13)
    scale = np.linalg.norm(grad.reshape(50, -1), axis=1)[:, None, None]
    assert np.all(np.abs(pgrad - grad[:, perm]) <= 1e-12 * scale)


def test_goal_hessian_matches_second_differences():
    rng = np.random.default_rng(8)
    world, _, goal = random_team(rng, 3)
    nav = TeamNavigationFunction(world, goal, 5.0)
    hess = nav.goal_hessian()
    # phi = gamma beta_g^(-1/k) + O(|dq|^3) at the goal (grad gamma = 0 there), so the second
    # difference (phi(g + h) + phi(g - h) - 2 phi(g)) / h^2 = H_ii + O(h): h = 1e-5 of rho leaves
    # an error of ~1e-5 relative (the third-order term over the second), and rounding
    # eps / (h^2 H) ~ 1e-6 relative.
    h = 1e-5 * world.free_radius
    for i in range(3):
        for d in range(3):
            e = np.zeros((3, 3))
            e[i, d] = h
            sec = (nav.value(goal + e) + nav.value(goal - e) - 2 * nav.value(goal)) / h**2
            assert abs(sec - hess[i, d]) <= 1e-4 * hess[i, d]


def assert_local_minimum(nav, config):
    """``config`` (N, 2) is a critical point of phi at the goal headings and no nearby point
    is lower: 200 random points at 1e-4 rho all have larger log phi."""
    q = np.c_[np.asarray(config), nav.goals[:, 2]]
    rho = nav.world.free_radius
    rng = np.random.default_rng(0)
    elsewhere = poses(nav.world, rng, 100, margin=1e-3)
    elsewhere[..., 2] = nav.goals[:, 2]
    typical = np.median(np.linalg.norm(nav.gradient(elsewhere).reshape(100, -1), axis=1))
    assert np.linalg.norm(nav.gradient(q)) < 1e-6 * typical
    d = rng.standard_normal((200, nav.n_robots, 2))
    d *= 1e-4 * rho / np.linalg.norm(d.reshape(200, -1), axis=1)[:, None, None]
    near = np.broadcast_to(q, (200, nav.n_robots, 3)).copy()
    near[..., :2] += d
    assert np.all(nav.log_value(near) > nav.log_value(q))


def test_check_k_finds_the_robots_blocking_each_other_at_small_k():
    world, _, goal = swap_world()
    nav = TeamNavigationFunction(world, goal, 2.0)
    found = check_k_multi(nav)
    # No obstacles: these minima come from the pair factors alone (robots blocking each other).
    assert not found.ok and found.spurious_minima
    for config in found.spurious_minima:
        assert_local_minimum(nav, config)
    chosen, final = choose_k_multi(nav)
    assert final.ok and final.tried == (2.0, 3.0) and chosen.k == 3.0
    assert final.n_converged == final.n_samples


# -- the laws ----------------------------------------------------------------------------------


def admissible_error(rng, u_max):
    """A nonlinear error map per robot row with |e_i|/u_i^max < c_ij |u_j|/u_j^max, sum_i c_ij < 1
    (conditions (3)-(4) in units of the drive limits; docs/navigation.md)."""
    c = rng.random((3, 3))
    c *= rng.uniform(0.1, 0.99, 3) / c.sum(0)
    w = rng.uniform(1, 1e3, (3, 3))

    def e(u, limits):
        j = np.argmax(np.abs(u) / limits, axis=1)
        rows = np.arange(len(u))
        uj = u[rows, j] / limits[rows, j]
        shape = np.sin(w[:, j].T * uj[:, None] + 1.0)
        return c[:, j].T * shape * np.abs(uj)[:, None] * 0.999 * limits

    return e, c


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), shaping=st.sampled_from(["none", "log"]))
def test_central_law_is_proposition_1_for_each_robot(seed, shaping):
    rng = np.random.default_rng(seed)
    world, _, goal = random_team(rng, 3)
    nav = TeamNavigationFunction(world, goal, float(rng.uniform(1, 8)))
    u_max = 10 ** rng.uniform([-3, -3, -1], [-1, -1, 0.5], (3, 3))  # one row per robot
    a = 10 ** rng.uniform(-2, 1, 3)
    ctrl = FavouredController(nav, u_max, a, shaping=shaping)
    q = poses(world, rng, 100, margin=0.0)
    u, j = ctrl.commands(q)
    # Corollary 1 per robot, one axis at a time.
    assert np.all(np.abs(u) <= u_max)
    mask = np.ones_like(u, dtype=bool)
    np.put_along_axis(mask, j[..., None], False, axis=2)
    assert np.all(u[mask] == 0.0)
    # Each robot's command is the single-robot law on its own block of the gradient.
    grad = nav.gradient(q)
    if shaping == "log":
        grad = grad / -np.expm1(nav.log_value(q))[:, None, None]  # 1 - phi, to full precision
    g = np.einsum("mnji,mnj->mni", rotation(q[..., 2]), grad)  # R(theta_i)^T grad_i
    score = np.abs(g) * u_max
    np.testing.assert_array_equal(j, np.argmax(score, axis=2))
    gj = np.take_along_axis(g, j[..., None], 2)[..., 0]
    uj = np.take_along_axis(u, j[..., None], 2)[..., 0]
    a_j = np.take_along_axis(ctrl.a_vec[None].repeat(100, 0), j[..., None], 2)[..., 0]
    lim = np.take_along_axis(u_max[None].repeat(100, 0), j[..., None], 2)[..., 0]
    np.testing.assert_allclose(uj, -lim * gj / (a_j + np.abs(gj)), rtol=1e-12)
    # Proposition 1 on the stacked system: Vdot = sum_i g_i . (u_i + e_i) and each robot's term
    # is <= -|u_ij| |g_ij| (1 - sum_k c_kj), hence so is the sum (rounding slack as in
    # test_laws: ~10 eps relative on each term).
    e, c = admissible_error(rng, u_max)
    flat_u = u.reshape(-1, 3)
    err = e(flat_u, np.broadcast_to(u_max, u.shape).reshape(-1, 3)).reshape(u.shape)
    qdot = np.einsum("mnij,mnj->mni", rotation(q[..., 2]), u + err)
    per_robot = np.sum(grad * qdot, axis=2)
    bound = -np.abs(uj) * np.abs(gj) * (1 - c.sum(0)[j])
    slack = 1e-12 * np.abs(uj) * np.sum(np.abs(g) * (1 + np.abs(qdot)), axis=2)
    assert np.all(per_robot <= bound + slack)
    moving = np.linalg.norm(g, axis=2) > 1e-9
    assert np.all(per_robot[moving] < 0)


def test_central_law_for_one_robot_is_the_favoured_controller():
    rng = np.random.default_rng(4)
    base = random_world(rng, robot_radius=0.008)
    goal = np.r_[base.sample_free(rng, 1, margin=1e-3)[0], 0.5]
    q = np.c_[base.sample_free(rng, 200), rng.uniform(-10, 10, 200)]
    prev = rng.integers(-1, 3, 200)
    single = NavigationFunction(base, goal, 4.0)
    multi = TeamNavigationFunction(MultiRobotWorld(base.workspace, base.obstacles, (0.008,)),
                                    goal[None], 4.0)
    for shaping in ("none", "log"):
        for argmax in ("rate", "paper"):
            ref = FavouredController(single, U_MAX, 0.7, argmax, shaping, 1.5)
            got = FavouredController(multi, U_MAX, 0.7, argmax, shaping, 1.5)
            u, j = ref.commands(q, prev)
            mu, mj = got.commands(q[:, None, :], prev[:, None])
            np.testing.assert_array_equal(mj[:, 0], j)
            # The gradients agree to ~1e-14 relative (test above); u_j = f(g_j) is smooth.
            np.testing.assert_allclose(mu[:, 0], u, rtol=1e-12, atol=0)


def test_hysteresis_and_whole_space_act_per_robot():
    world, start, goal = swap_world()
    nav = TeamNavigationFunction(world, goal, 3.0)
    rng = np.random.default_rng(1)
    q = poses(world, rng, 200, margin=0.0)
    u_max = np.array([[0.01, 0.01, 0.5], [0.004, 0.01, 0.2], [0.01, 0.002, 1.0]])
    free, j0 = FavouredController(nav, u_max).commands(q)
    # Robot 0 keeps any previous axis (h huge), robot 1 has h = 1 (paper), robot 2 a finite h.
    prev = np.broadcast_to(np.array([2, 2, 2]), (200, 3))
    _, jh = FavouredController(nav, u_max, hysteresis=[1e300, 1.0, 1.0]).commands(q, prev)
    assert np.all(jh[:, 0] == 2)
    np.testing.assert_array_equal(jh[:, 1:], j0[:, 1:])
    w, d = WholeSpaceController(nav, u_max).commands(q)
    assert np.all(d == -1)
    # Each robot is scaled to its own limits (one rounding of a division) ...
    assert np.all(np.abs(w) <= u_max * (1 + 2 * EPS))
    # ... by a positive factor of its own: the direction of -G_i g_i is kept, so each robot's
    # share of dV/dt is <= 0.
    grad = nav.gradient(q)
    g = np.einsum("mnji,mnj->mni", rotation(q[..., 2]), grad)
    assert np.all(np.sum(w * g, axis=2) <= 0)
    raw = -WholeSpaceController(nav, u_max).gain * g
    cross = np.linalg.norm(np.cross(raw / u_max, w / u_max), axis=2)
    assert np.all(cross <= 1e-12 * np.linalg.norm(raw / u_max, axis=2) ** 2 + 1e-300)


# -- the simulation ----------------------------------------------------------------------------


def time_bound(ctrl, tol):
    """A generous time for all robots to arrive (the comment says why it is generous).

    Far from its goal a robot under the -log(1 - phi) shaping moves at ~u_max (|g| >> a), and a
    path round the obstacles and the other robots is no longer than a diameter plus half the
    circumference of each of them inflated by the robot, L_i = 2 rho + pi (sum_o (r_o + r_i) +
    sum_j (r_i + r_j)); one axis at a time lengthens it by sqrt(2); turning takes pi / u_theta.
    In the linear zone each axis decays at >= min lambda, one axis at a time: 3 ln(rho/tol) /
    lambda. The Lyapunov argument does not say the robots progress together, so the bound adds
    the robots' times, as if they moved in turn.
    """
    nav = ctrl.nav
    world = nav.world
    rho = world.free_radius
    r = world.radius_array
    ob = np.array([o.radius for o in world.obstacles])
    lam = ctrl.goal_rates().min(axis=1)
    total = 0.0
    for i in range(world.n_robots):
        length = 2 * rho + math.pi * (np.sum(ob + r[i]) + np.sum(np.delete(r, i) + r[i]))
        total += math.sqrt(2) * length / ctrl.u_max[i, :2].min() + math.pi / ctrl.u_max[i, 2]
        total += 3 * math.log(rho / tol) / lam[i]
    return total


# make test-all: four random teams to arrival, ~14 s; benchmarks/random_worlds.py runs 50
@pytest.mark.slow
@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 3]))
def test_random_worlds_all_robots_arrive_without_collision(seed, n):
    rng = np.random.default_rng(seed)
    world, start, goal = random_team(rng, n, n_obstacles=int(rng.integers(0, 3)))
    nav, found = choose_k_multi(TeamNavigationFunction(world, goal, 2.0), starts=start[None])
    assert found.ok
    ctrl = FavouredController(nav, U_MAX, 1.0, shaping="log")
    t_end = time_bound(ctrl, REACH_DISTANCE)
    res = simulate_multi(nav, ctrl, PaperError(U_MAX, floor=0.01), q0=start, t_end=t_end,
                         seed=seed % 1000)
    assert not res.any_collided and np.all(res.min_clearance_m > 0)
    assert all(t is not None for t in res.time_to_100um_s)
    assert np.all(res.final_distance_m <= REACH_DISTANCE)  # the run stops when all are in
    assert res.t[-1] < t_end


def test_same_seed_same_bits_and_result_layout():
    world, start, goal = swap_world()
    nav = TeamNavigationFunction(world, goal, 3.0)
    ctrl = FavouredController(nav, U_MAX, 1.0, shaping="log", hysteresis=1.2)
    err = PaperError(U_MAX, floor=0.01)
    kw = {"q0": start, "t_end": 1.0}
    a = simulate_multi(nav, ctrl, err, seed=7, **kw)
    b = simulate_multi(nav, ctrl, err, seed=7, **kw)
    per_robot = simulate_multi(nav, ctrl, [PaperError(U_MAX, floor=0.01)] * 3, seed=7, **kw)
    other = simulate_multi(nav, ctrl, err, seed=8, **kw)
    for field in ("pose", "u", "error", "direction"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        # One model for all rows draws what N models in index order draw.
        np.testing.assert_array_equal(getattr(a, field), getattr(per_robot, field))
    assert not np.array_equal(a.pose, other.pose)
    n = len(a.t)
    assert n == 101 and a.pose.shape == (n, 3, 3) and a.direction.shape == (n, 3)
    assert a.pairwise_clearance.shape == (n, 3) and a.clearance.shape == (n, 3)
    s = a.summary()
    assert len(s["robots"]) == 3 and s["collided"] is False
    assert set(s["robots"][0]) >= {"final_distance_m", "time_to_100um_s", "collided",
                                   "min_clearance_m"}
    assert s["min_pairwise_clearance_m"] == pytest.approx(a.pairwise_clearance.min())
    track = a.robot(1)
    np.testing.assert_array_equal(track.pose, a.pose[:, 1])
    np.testing.assert_array_equal(track.distance,
                                  np.linalg.norm(a.pose[:, 1, :2] - goal[1, :2], axis=1))


class TowardEachOther:
    """Robots 0 and 1 drive at each other at 10 mm/s along x (headings 0); robot 2 stays."""

    def commands(self, q, previous=None):
        u = np.zeros_like(q)
        u[:, 0, 0], u[:, 1, 0] = 0.01, -0.01
        return u, np.zeros(q.shape[:2], dtype=int)


def test_robots_meeting_is_a_collision_and_stops_the_run():
    world = MultiRobotWorld(Disc((0.0, 0.0), 0.06), (), (0.01, 0.008, 0.01))
    start = np.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.035, 0.0]])
    goal = np.array([[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0], [0.0, -0.035, 0.0]])
    nav = TeamNavigationFunction(world, goal, 3.0)
    # A deterministic error of +1 mm/s along x on every robot: the pair closes at 20 mm/s and
    # touches when the 40 mm gap has shrunk to r_0 + r_1 = 18 mm, after 1.1 s.
    drift = FunctionError(lambda u: np.tile([0.001, 0.0, 0.0], (len(u), 1)))
    res = simulate_multi(nav, TowardEachOther(), drift, q0=start, dt=0.01, t_end=5.0)
    t_hit = (0.04 - 0.018) / 0.02
    assert t_hit <= res.t[-1] < t_hit + 0.01 + 1e-9
    assert res.pairwise_clearance[-1, 0] <= 0 and np.all(res.pairwise_clearance[:-1, 0] > 0)
    assert res.collided.tolist() == [True, True, False] and res.any_collided
    assert res.summary()["collided"] is True
    assert res.min_clearance_m[0] <= 0 and res.min_clearance_m[2] > 0


def test_symmetric_swap_stalls_at_a_saddle_and_the_paper_error_frees_it():
    world, start, goal = swap_world()
    nav = TeamNavigationFunction(world, goal, 3.0)
    ctrl = FavouredController(nav, U_MAX, 1.0, shaping="log")
    # No error: the law keeps the mirror symmetry exactly (robot 0 only ever moves along its
    # body y, robots 1 and 2 mirror each other) and the run settles at a symmetric critical
    # point 72 mm from the goals.
    res = simulate_multi(nav, ctrl, None, q0=start, t_end=4.0)
    assert not res.any_collided and np.all(res.final_distance_m > 0.07)
    np.testing.assert_array_equal(res.pose[:, 0, 0], 0.0)
    assert np.max(np.abs(res.pose[-1] - res.pose[-100])) < 1e-12  # still for the last second
    q = res.pose[-1]
    typical = np.linalg.norm(nav.gradient(start))
    assert np.linalg.norm(nav.gradient(q)) < 1e-9 * typical
    # A saddle, not a minimum: the Hessian in the six positions (central differences of the
    # analytic gradient, O(h^2)) has a negative eigenvalue; the escape direction is antisymmetric.
    h = 1e-6
    rows = []
    for a in range(6):
        e = np.zeros((3, 3))
        e[a // 2, a % 2] = h
        rows.append(((nav.gradient(q + e) - nav.gradient(q - e))[:, :2] / (2 * h)).ravel())
    eig = np.linalg.eigvalsh((np.array(rows) + np.array(rows).T) / 2)
    assert eig[0] < 0 < eig[-1]
    # The paper's random error breaks the symmetry: all three arrive without contact.
    res = simulate_multi(nav, ctrl, PaperError(U_MAX, floor=0.01), q0=start, t_end=40.0)
    assert not res.any_collided and np.all(res.final_distance_m <= REACH_DISTANCE)


# -- bad input ---------------------------------------------------------------------------------


WS = Disc((0.0, 0.0), 0.06)
OBS = (Disc((0.0, 0.02), 0.005),)
GOOD = np.array([[-0.03, -0.02, 0.0], [0.03, -0.02, 0.0]])


def make_nav(goals=GOOD, radii=(0.008, 0.008), obstacles=OBS, k=3.0):
    return TeamNavigationFunction(MultiRobotWorld(WS, obstacles, radii), goals, k)


def run_from(starts):
    nav = make_nav()
    return simulate_multi(nav, FavouredController(nav, U_MAX), None, q0=starts, t_end=0.1)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: run_from([[0.0, -0.03, 0.0], [0.01, -0.03, 0.0]]),
         r"robots\[1\]\.start .* overlaps robots\[0\]\.start .* need > 0\.016 m"),
        (lambda: make_nav(goals=[[0.02, -0.02, 0.0], [0.02, -0.02, 1.0]]),
         r"robots\[1\]\.goal .* has the same position as robots\[0\]\.goal"),
        (lambda: make_nav(goals=[[0.02, -0.02, 0.0], [0.03, -0.02, 0.0]]),
         r"robots\[1\]\.goal .* overlaps robots\[0\]\.goal"),
        (lambda: make_nav(goals=[[0.0, 0.02, 0.0], [0.03, -0.02, 0.0]]),
         r"robots\[0\]\.goal \[0\.0, 0\.02, 0\.0\] is not free"),
        (lambda: make_nav(goals=[[0.03, -0.02, 0.0], [0.07, 0.0, 0.0]]),
         r"robots\[1\]\.goal \[0\.07, 0\.0, 0\.0\] is not free"),
        (lambda: make_nav(goals=GOOD[:1]), r"robots\[\*\]\.goal must be 2 poses"),
        (lambda: make_nav(radii=(0.008, 0.06)), r"robots\[1\]\.radius 0\.06 m leaves no room"),
        (lambda: make_nav(radii=(0.008, -1.0)), r"robots\[1\]\.radius must be .* > 0 m"),
        (lambda: make_nav(radii=()), r"robots: at least one robot"),
        (lambda: MultiRobotWorld(WS, (), (0.03,) * 5), r"robots: 5 robots .* cover more area"),
        (lambda: make_nav(radii=(0.008, 0.03), obstacles=(Disc((0.0, 0.0), 0.01),)),
         r"robots\[1\] \(radius 0\.03 m\): obstacles\[0\] .* touches the shrunk workspace"),
        (lambda: make_nav(k=0.5), r"navigation\.k must be a finite number >= 1"),
        (lambda: FavouredController(make_nav(), [[0.01, 0.01, 0.5], [0.01, 0.0, 0.5]]),
         r"robots\[1\]\.u_max must be 3 positive numbers"),
        (lambda: FavouredController(make_nav(), np.ones((3, 3))),
         r"controller\.u_max must be 3 positive numbers or one such triple per robot \(2\)"),
        (lambda: FavouredController(make_nav(), U_MAX, a=[1.0, 0.0]),
         r"robots\[1\]\.a must be > 0"),
        (lambda: FavouredController(make_nav(), U_MAX, hysteresis=[1.0, 0.5]),
         r"robots\[1\]\.hysteresis must be >= 1"),
        (lambda: WholeSpaceController(make_nav(), U_MAX, a=[1.0, 2.0, 3.0]),
         r"controller\.a must be one number or 2"),
    ],
)
def test_bad_input_gets_one_line_naming_the_field(build, match):
    with pytest.raises(ScenarioError, match=match) as info:
        build()
    assert "\n" not in str(info.value)


def test_a_robot_world_is_a_sphere_world_per_robot():
    world = MultiRobotWorld(WS, OBS, (0.006, 0.01))
    assert world.worlds[1] == SphereWorld(WS, OBS, 0.01)
    p = np.array([[0.0, -0.03], [0.0, 0.0]])
    np.testing.assert_allclose(world.clearance(p), [world.worlds[0].clearance(p[0]),
                                                    world.worlds[1].clearance(p[1])])
    np.testing.assert_allclose(world.pairwise_clearance(p), [0.03 - 0.016])
