"""Controllers: Corollary 1 (bounded inputs), Proposition 1 (phi decreases), argmax rules."""

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import (
    Argmax,
    Command,
    FavouredController,
    FunctionError,
    NavigationFunction,
    Shaping,
    WholeSpaceController,
    body_gradient,
    random_world,
    rotation,
    simulate,
)
from stickslip_mj.closed_loop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCEN = load_scenario(ROOT / "scenarios" / "paper_sim.toml")


def any_favoured_law(test):
    """A property over random worlds, goals and limits (setup) and every favoured-law variant."""
    return settings(max_examples=40, deadline=None)(given(
        seed=st.integers(0, 2**32 - 1),
        argmax=st.sampled_from(list(Argmax)),
        shaping=st.sampled_from(list(Shaping)),
    )(test))


def setup(seed):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    goal = np.r_[world.sample_free(rng, 1, margin=1e-3)[0], rng.uniform(-np.pi, np.pi)]
    nav = NavigationFunction(world, goal, float(rng.uniform(1, 8)))
    q = np.c_[world.sample_free(rng, 200), rng.uniform(-10, 10, 200)]
    u_max = 10 ** rng.uniform([-3, -3, -1], [-1, -1, 0.5])
    a = 10 ** rng.uniform(-2, 1)
    return rng, nav, q, u_max, a


@any_favoured_law
def test_corollary_1_inputs_within_limits(seed, argmax, shaping):
    _, nav, q, u_max, a = setup(seed)
    u, j = FavouredController(nav, u_max, a, argmax, shaping).commands(q)
    # |u_j| = u_j^max |g| / (a + |g|) <= u_j^max exactly in floating point too (x / (a + x) <= 1).
    assert np.all(np.abs(u) <= u_max)
    # One favoured axis at a time: the others are exactly zero.
    mask = np.ones_like(u, dtype=bool)
    mask[np.arange(len(q)), j] = False
    assert np.all(u[mask] == 0.0)
    w, _ = WholeSpaceController(nav, u_max, a, shaping).commands(q)
    # Uniform scaling by 1/max(1, max|u_i|/u_i^max) leaves the largest ratio at 1 up to one
    # rounding of a division (eps).
    assert np.all(np.abs(w) <= u_max * (1 + 2 * np.finfo(float).eps))
    # Direction kept: w is a non-negative multiple of -G g.
    raw = -WholeSpaceController(nav, u_max, a).gain * body_gradient(nav, q, shaping)
    cross = np.linalg.norm(np.cross(raw / u_max, w / u_max), axis=1)
    assert np.all(cross <= 1e-12 * np.linalg.norm(raw / u_max, axis=1) ** 2 + 1e-300)
    assert np.all(np.sum(raw * w / u_max**2, axis=1) >= 0)


def test_single_pose_call_returns_command():
    nav = SCEN.navigation_function()
    cmd = FavouredController(nav, [0.01, 0.01, 0.5])(SCEN.start)
    assert isinstance(cmd, Command) and cmd.u.shape == (3,) and cmd.direction in (0, 1, 2)
    cmd = WholeSpaceController(nav, [0.01, 0.01, 0.5])(SCEN.start)
    assert cmd.direction is None and cmd.u.shape == (3,)


def test_argmax_rules_differ_as_documented():
    nav = SCEN.navigation_function()
    # 1 mm from the goal, 2 rad off: raw |g_theta| (1/rad) is below |g_x|, |g_y| (1/m), but
    # u_theta^max = 0.5 rad/s vs 0.01 m/s makes rotation the fastest way down with "rate".
    q = np.array([SCEN.goal[0] + 1e-3, SCEN.goal[1], SCEN.goal[2] + 2.0])
    g = body_gradient(nav, q[None])[0]
    u_max = np.array([0.01, 0.01, 0.5])
    _, jp = FavouredController(nav, u_max, argmax="paper").commands(q)
    _, jr = FavouredController(nav, u_max, argmax="rate").commands(q)
    assert jp[0] == np.argmax(np.abs(g)) != 2
    assert jr[0] == np.argmax(np.abs(g) * u_max) == 2


def admissible_error(rng, u_max, scaled):
    """A random nonlinear error map with |e_i(u o sigma_j)| < c_ij |u_j| and sum_i c_ij < 1.

    With ``scaled`` the bound is in units of u_max (|e_i|/u_i^max < c_ij |u_j|/u_j^max), the
    form under which Proposition 1 holds for the "rate" argmax (docs/navigation.md).
    """
    c = rng.random((3, 3))
    c *= rng.uniform(0.1, 0.99, 3) / c.sum(0)  # column sums in (0.1, 0.99)
    w = rng.uniform(1, 1e3, (3, 3))

    def e(u):
        j = np.argmax(np.abs(u), axis=1)
        uj = u[np.arange(len(u)), j]
        shape = np.sin(w[:, j].T * uj[:, None] + 1.0)  # in [-1, 1], nonlinear in u
        out = c[:, j].T * shape * np.abs(uj)[:, None] * 0.999
        if scaled:
            out *= u_max / u_max[j][:, None]
        return out

    return e, c


@any_favoured_law
def test_proposition_1_phi_decreases_under_admissible_errors(seed, argmax, shaping):
    rng, nav, q, u_max, a = setup(seed)
    ctrl = FavouredController(nav, u_max, a, argmax, shaping)
    e, c = admissible_error(rng, u_max, scaled=argmax is Argmax.RATE)
    u, j = ctrl.commands(q)
    qdot = np.einsum("nij,nj->ni", rotation(q[:, 2]), u + e(u))
    vdot = np.sum(nav.gradient(q) * qdot, axis=1)
    g = body_gradient(nav, q)
    gj = np.abs(g[np.arange(len(q)), j])
    uj = np.abs(u[np.arange(len(q)), j])
    # Proof of Prop. 1: Vdot <= -|u_j||g_j| (1 - sum_i c_ij) (scaled c for "rate"); the law and the
    # error carry ~10 eps relative rounding, so allow that much slack on the bound.
    bound = -uj * gj * (1 - c.sum(0)[j])
    slack = 1e-12 * uj * np.sum(np.abs(g) * (1 + np.abs(qdot)), axis=1)
    assert np.all(vdot <= bound + slack)
    # phi's gradient (V = phi) is parallel to that of -log(1 - phi), so the sign is the same.
    away = np.linalg.norm(g, axis=1) > 1e-9
    assert np.all(vdot[away] < 0)


def test_proposition_1_along_simulated_model_2():
    nav = SCEN.navigation_function()
    u_max = np.array(SCEN.controller.u_max)
    rng = np.random.default_rng(5)
    e, c = admissible_error(rng, u_max, scaled=True)
    ctrl = FavouredController(nav, u_max, SCEN.controller.a)
    res = simulate(SCEN.world, nav, ctrl, FunctionError(e), q0=SCEN.start, dt=0.01, t_end=8.0)
    qdot = np.einsum("nij,nj->ni", rotation(res.pose[:, 2]), res.u + e(res.u))
    vdot = np.sum(nav.gradient(res.pose) * qdot, axis=1)
    moving = np.linalg.norm(res.u, axis=1) > 0
    assert moving.sum() > 700
    assert np.all(vdot[moving] < 0)
    # And phi itself decreases sample to sample along the run (dt small enough here).
    assert np.all(np.diff(nav.value(res.pose)) <= 0)
