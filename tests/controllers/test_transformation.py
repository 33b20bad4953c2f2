"""The navigation transformation's guarantees (controllers/transformation.py), on random worlds."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize

from controllers import ScenarioError, TransformationNavigation, scenario_from_dict
from controllers.random_scenarios import TEAM, random_scenario
from stickslip_mj.cli import main

# derandomize: the same examples every run (tests are deterministic).
WORLDS = settings(max_examples=12, deadline=None, derandomize=True)
SEEDS = st.integers(0, 100_000)


def _nav(seed: int) -> TransformationNavigation:
    scen = scenario_from_dict(random_scenario(seed))
    return TransformationNavigation(scen.world, scen.goal)


def _free_poses(nav: TransformationNavigation, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = nav.world.sample_free(rng, n, margin=1e-3 * nav.world.free_radius)
    return np.c_[p, rng.uniform(-np.pi, np.pi, n)]


@WORLDS
@given(SEEDS)
def test_gradient_matches_central_differences(seed):
    # Central differences of phi with step h = 1e-7 m (rad): truncation O(h^2 phi''') and
    # rounding eps / h ~ 2e-9 relative to phi ~ 1; phi''' grows like 1 / delta^3 at a distance
    # delta from a wall, >= 1e-3 rho = 66 um here, so h^2 / delta^2 ~ 2e-6: 1e-4 covers both.
    nav = _nav(seed)
    q = _free_poses(nav, 40, seed)
    grad = nav.gradient(q)
    h = 1e-7
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = (nav.value(q + e) - nav.value(q - e)) / (2 * h)
        assert np.all(np.abs(fd - grad[:, i]) <= 1e-4 * np.abs(grad).max(axis=1))


@WORLDS
@given(SEEDS)
def test_every_other_critical_point_is_a_saddle(seed):
    # grad psi = 0 is a polynomial of degree m: exactly m critical points besides the goal,
    # each a saddle of a harmonic function, mapped back through the diffeomorphism T.
    nav = _nav(seed)
    m = len(nav.world.obstacles)
    saddles = nav.saddles()
    assert len(saddles) == m
    h = 1e-7
    for s in saddles:
        q = np.r_[s, nav.goal[2]]
        assert bool(nav.world.is_free(s))
        hess = np.array([(nav.gradient(q + e)[:2] - nav.gradient(q - e)[:2]) / (2 * h)
                         for e in (np.array([h, 0, 0]), np.array([0, h, 0]))])
        # critical: the gradient is what the Hessian gives 1 nm away (roots and bisection
        # place the saddle to ~1e-12 rho; 1 nm = 1.5e-8 rho leaves margin)
        assert np.abs(nav.gradient(q)).max() <= np.abs(hess).max() * 1e-9
        assert np.linalg.det((hess + hess.T) / 2) < 0  # indefinite: a saddle, not a minimum


# make test-all: a 61 x 61 grid and descents, ~40 s of one core; test_descent_reaches_the_goal and
# the saddle test keep the kind in make test
@pytest.mark.slow
@settings(max_examples=2, deadline=None, derandomize=True)
@given(SEEDS)
def test_no_local_minimum_but_the_goal_on_a_grid(seed):
    # Every minimum lies in theta = theta_goal (phi increases with sin^2(dtheta / 2)).
    nav = _nav(seed)
    c0 = np.asarray(nav.world.workspace.center)
    rho = nav.world.free_radius
    n = 61
    xs = np.linspace(c0[0] - rho, c0[0] + rho, n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    q = np.c_[gx.ravel(), gy.ravel(), np.full(n * n, nav.goal[2])]
    free = nav.world.is_free(q[:, :2]).reshape(n, n)
    lv = np.where(free, nav.log_value(q).reshape(n, n), np.inf)
    pad = np.pad(lv, 1, constant_values=np.inf)
    is_min = free.copy()
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                is_min &= lv < pad[1 + dx:1 + dx + n, 1 + dy:1 + dy + n]
    h = xs[1] - xs[0]
    level = _reach_level(nav)
    for i, j in np.argwhere(is_min):
        if np.hypot(xs[i] - nav.goal[0], xs[j] - nav.goal[1]) <= 1.5 * h:
            continue  # the goal's cell
        # A grid minimum elsewhere lies in a valley narrower than the grid (beside a wall, the
        # annulus maps' compression): it must descend to the goal.
        end = _descend(nav, np.array([xs[i], xs[j], nav.goal[2]]), level)
        assert np.linalg.norm(end[:2] - nav.goal[:2]) < REACH * rho


REACH = 1e-3
"""Descents must end within REACH * rho of the goal."""


def _reach_level(nav: TransformationNavigation) -> float:
    """A log phi below phi's minimum on the circle ``|p - g| = REACH rho`` (any heading).

    phi >= this on the whole circle, so the component of ``{log phi < level}`` that holds a
    point inside the circle lies inside it: a descent (monotone in phi) that is inside with
    log phi below the level ends inside. The minimum over the circle is at theta_goal (phi
    increases with sin^2(dtheta / 2)); sampled at 0.1 degree, where phi ~ K |dp|^2 (1 + O(REACH))
    varies by < 1e-5 relative between samples; log 0.5 below the sample minimum covers that.
    """
    ang = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    r = REACH * nav.world.free_radius
    q = np.c_[nav.goal[0] + r * np.cos(ang), nav.goal[1] + r * np.sin(ang),
              np.full(ang.size, nav.goal[2])]
    return float(nav.log_value(q).min()) + np.log(0.5)


def _descend(nav: TransformationNavigation, q0: np.ndarray, level: float | None = None
             ) -> np.ndarray:
    """L-BFGS on log phi in normalised units from ``q0`` (3,): where the descent ends.

    With ``level`` (:func:`_reach_level`) it stops at the first iterate inside the REACH circle
    with log phi below the level: from there it cannot leave the circle (the iterates decrease
    phi), so it ends inside, which is what the tests assert; the rest of the descent is skipped.
    """
    rho = nav.world.free_radius
    unit = np.array([rho, rho, 1.0])

    def f(u: np.ndarray) -> tuple[float, np.ndarray]:
        lp, grad = nav.log_value_and_gradient(u * unit)
        return float(lp), grad * unit / max(np.exp(lp), 1e-300)

    def arrived(intermediate_result: optimize.OptimizeResult) -> None:
        x = intermediate_result.x * unit
        if (level is not None and intermediate_result.fun < level
                and np.linalg.norm(x[:2] - nav.goal[:2]) < REACH * rho):
            raise StopIteration

    res = optimize.minimize(f, q0 / unit, jac=True, method="L-BFGS-B", callback=arrived,
                            options={"maxiter": 3000, "gtol": 1e-12, "ftol": 0.0})
    return res.x * unit


@settings(max_examples=2, deadline=None, derandomize=True)
@given(SEEDS)
def test_descent_reaches_the_goal(seed):
    # From 6 random starts a descent of log phi ends within 1e-3 rho of the goal (a start on a
    # saddle's stable curve is a measure-zero event). The annulus maps compress the radius by
    # up to 1 + 3 r_i / eps_i (here ~10-80): phi has narrow valleys beside the obstacles, which
    # fixed-step descent crawls through; L-BFGS follows them.
    nav = _nav(seed)
    rho = nav.world.free_radius
    level = _reach_level(nav)
    for q0 in _free_poses(nav, 6, seed + 1):
        end = _descend(nav, q0, level)
        assert np.linalg.norm(end[:2] - nav.goal[:2]) < REACH * rho


@WORLDS
@given(SEEDS)
def test_admissible_one_on_the_boundary(seed):
    # Near obstacle i at a distance delta, 1 - phi ~ C delta^(2 w_i) (w_i = 1 / (m + 1)); near
    # the outer boundary 1 - phi ~ C delta^(2 (1 - sum w)) = C delta^(2 / (m + 1)). The slope of
    # log(1 - phi) against log delta between delta = 1e-9 and 1e-12 (normalised) is that
    # exponent up to O(delta^(2 w)) <= 1e-3: tolerance 1e-2. phi -> 1 on every boundary.
    nav = _nav(seed)
    rho = nav.world.free_radius
    c0 = np.asarray(nav.world.workspace.center)
    m = len(nav.world.obstacles)
    rays = [(c, r, 2 / (m + 1)) for c, r in zip(nav.world.centers, nav.world.inflated_radii,
                                                 strict=True)]
    direction = np.array([np.cos(0.3), np.sin(0.3)])
    for c, r, expo in rays:
        pts = [c + direction * (r + d * rho) for d in (1e-9, 1e-12)]
        om = [-np.expm1(nav.log_value(np.r_[p, nav.goal[2]])) for p in pts]
        assert np.log(om[0] / om[1]) / np.log(1e3) == pytest.approx(expo, abs=1e-2)
    pts = [c0 + direction * (rho - d * rho) for d in (1e-9, 1e-12)]
    om = [-np.expm1(nav.log_value(np.r_[p, nav.goal[2]])) for p in pts]
    assert np.log(om[0] / om[1]) / np.log(1e3) == pytest.approx(2 / (m + 1), abs=1e-2)
    assert np.all(nav.value(_free_poses(nav, 200, seed)) < 1)


@WORLDS
@given(SEEDS)
def test_the_goal_is_the_unique_minimum_with_the_stated_hessian(seed):
    nav = _nav(seed)
    assert nav.value(nav.goal) == 0.0
    assert np.all(nav.value(_free_poses(nav, 200, seed)) > 0)
    # phi = (1/2) H_ii h^2 + O(h^3) near the goal: (phi(+h) + phi(-h)) / h^2 = H_ii (1 + O(h^2))
    h = 1e-6
    for i, hii in enumerate(nav.goal_hessian()):
        e = np.zeros(3)
        e[i] = h
        assert (nav.value(nav.goal + e) + nav.value(nav.goal - e)) / h**2 == pytest.approx(
            hii, rel=1e-5)


def test_runs_through_the_cli_with_its_verdict(tmp_path, capsys):
    data = random_scenario(18)  # where Rimon-Koditschek needs k = 16
    lines = ["[workspace]", "center = [0.0, 0.0]", f"radius = {data['workspace']['radius']!r}"]
    for o in data["obstacles"]:
        lines += ["[[obstacles]]", f"center = {list(o['center'])}", f"radius = {o['radius']!r}"]
    r = data["robot"]
    lines += ["[robot]", f"radius = {r['radius']!r}", f"start = {r['start']}",
              f"goal = {r['goal']}", "[navigation]", 'kind = "transformation"',
              "[simulation]", "t_end = 0.05"]
    path = tmp_path / "w.toml"
    path.write_text("\n".join(lines) + "\n")
    rc = main(["navigate", "--scenario", str(path), "--out", str(tmp_path / "o"), "--json",
               "--no-figures"])
    nav = json.loads(capsys.readouterr().out)["navigation"]
    assert rc == 0 and nav["kind"] == "transformation" and nav["k"] is None
    assert nav["check_method"] == "construction" and nav["k_tried"] == []


def test_a_team_is_refused_with_the_reason():
    data = random_scenario(0, TEAM)
    data["navigation"] = {"kind": "transformation"}
    with pytest.raises(ScenarioError, match="is for one robot"):
        scenario_from_dict(data)
