"""Checked before moving (issue 23): k = "auto" picks, a bad k is refused, the verdict is output."""

import json
from pathlib import Path

import numpy as np
import pytest

from controllers import K_LADDER, scenario_from_dict
from controllers.central import FavouredController
from controllers.grid_check import check_k, descend_ratio, ratio_terms
from controllers.navcheck import SLOW_REQUEST
from controllers.random_scenarios import random_scenario
from controllers.shaping import Shaping
from stickslip_mj.cli import main

ROOT = Path(__file__).resolve().parents[2]
SEED = 5  # a random world where k = 4 leaves a spurious minimum and k = 5 is the first to pass


def _toml(data: dict, extra: str = "", t_end: float = 0.1) -> str:
    """The random scenario as the TOML a user would write (no [navigation] / [controller])."""
    lines = ["[workspace]", f"center = {data['workspace']['center']}",
             f"radius = {data['workspace']['radius']!r}"]
    for o in data["obstacles"]:
        lines += ["[[obstacles]]", f"center = {list(o['center'])}", f"radius = {o['radius']!r}"]
    r = data["robot"]
    lines += ["[robot]", f"radius = {r['radius']!r}", f"start = {r['start']}",
              f"goal = {r['goal']}", "[simulation]", f"t_end = {t_end!r}"]
    return "\n".join(lines) + "\n" + extra


def _navigate(tmp_path, text: str, capsys, *extra: str):
    path = tmp_path / "world.toml"
    path.write_text(text)
    rc = main(["navigate", "--model", "kinematic", "--scenario", str(path),
               "--out", str(tmp_path / "out"), "--no-figures", *extra])
    return rc, capsys.readouterr()


def test_a_k_with_spurious_minima_is_refused_in_one_line(tmp_path, capsys):
    rc, cap = _navigate(tmp_path, _toml(random_scenario(SEED), "[navigation]\nk = 4.0\n"), capsys)
    assert rc == 2
    err = cap.err
    assert err.startswith("stickslip navigate: error: navigation.k = 4 leaves")
    assert "the smallest k that passes is 5" in err and "k = \"auto\"" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything ran or was written


def test_auto_is_the_default_picks_that_k_and_arrives(tmp_path, capsys):
    rc, cap = _navigate(tmp_path, _toml(random_scenario(SEED)), capsys, "--json")
    assert rc == 0
    out = json.loads(cap.out)
    nav = out["navigation"]
    assert nav["k"] == 5.0 and nav["k_source"] == "auto" and nav["check_ok"] is True
    assert nav["check_method"] == "grid" and nav["k_tried"] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert nav["start_request_fraction"]["favoured"][0] > SLOW_REQUEST
    assert out["collided"] is False  # arrival: benchmarks/random_worlds.py, 200 worlds
    assert out["figures"] == []  # --no-figures


def test_a_given_k_that_passes_runs_as_given(tmp_path, capsys):
    rc, cap = _navigate(tmp_path, _toml(random_scenario(SEED), "[navigation]\nk = 6.0\n"),
                        capsys, "--json")
    assert rc == 0
    nav = json.loads(cap.out)["navigation"]
    assert nav["k"] == 6.0 and nav["k_source"] == "given" and nav["k_tried"] == [6.0]


def test_a_team_reports_its_check(tmp_path, capsys):
    text = (ROOT / "scenarios" / "swap3.toml").read_text().replace("t_end = 30.0  # s",
                                                                   "t_end = 0.02")
    rc, cap = _navigate(tmp_path, text, capsys, "--json")
    nav = json.loads(cap.out)["navigation"]
    assert rc == 0 and nav["k"] == 3.0 and nav["k_source"] == "given"
    assert nav["check_method"] == "descents" and nav["start_converged"] is True


def test_a_flat_start_is_reported_before_the_run(tmp_path, capsys):
    # swap3 with the paper's law on phi itself: docs/navigation.md measures 0.07-0.08 mm/s at
    # the start, under 1 % of the 10 mm/s u_max (the stacked gamma makes phi flat there).
    text = (ROOT / "scenarios" / "swap3.toml").read_text().replace(
        'shaping = "log"', 'shaping = "none"').replace("t_end = 30.0  # s", "t_end = 0.02")
    rc, cap = _navigate(tmp_path, text, capsys)
    assert rc == 0
    assert cap.err.startswith("note: at robots 0, 1, 2 the favoured law requests")
    assert cap.err.count("\n") == 1


def test_paper_defaults_are_available_by_name():
    data = random_scenario(SEED)
    data["navigation"] = {"defaults": "paper"}
    scen = scenario_from_dict(data)
    assert scen.navigation.k == 4.0 and scen.controller.shaping == "none"
    assert scenario_from_dict(random_scenario(SEED)).controller.shaping == "log"


@pytest.mark.parametrize("k", [K_LADDER[-1]])
def test_log_shaping_keeps_moving_at_the_largest_k(k):
    # Before the plateau form of log phi, 1 - phi rounded to 0 over a quarter of this world's
    # free space at k = 32-50 and the shaped law asked for nothing there. Every pose more than
    # 1 mm from the goal must now ask for more than SLOW_REQUEST of u_max. At 1 mm the linear
    # law asks u_max H d / (a + H d) with H = 2 beta_g^(-1/k) / rho^2 >= 2 / (0.066 m)^2, i.e.
    # at least 0.31 of u_max, so the floor is not the goal's linear zone.
    scen = scenario_from_dict(random_scenario(2))
    nav = scen.with_k(float(k))
    rng = np.random.default_rng(0)
    q = np.c_[scen.world.sample_free(rng, 4000), rng.uniform(-np.pi, np.pi, 4000)]
    q = q[np.linalg.norm(q[:, :2] - scen.goal[:2], axis=1) > 1e-3]
    law = FavouredController(nav, np.asarray(scen.controller.u_max), 1.0,
                             shaping=Shaping.LOG)
    u, _ = law.commands(q)
    frac = np.max(np.abs(u) / np.asarray(scen.controller.u_max), axis=1)
    assert frac.min() > SLOW_REQUEST


def test_no_false_minimum_on_the_plateau():
    # Seed 18 at k = 32: where phi rounds to 1 the gradient of phi is below L-BFGS's tolerance,
    # the old polish stopped at the grid point and reported a "minimum" at (61.6, 17.2) mm (and
    # some minimum at every k of the ladder). The check now compares and descends
    # L = k log gamma - log beta (an increasing function of phi, with no plateau): the
    # candidates descend to the goal.
    nav = scenario_from_dict(random_scenario(18)).with_k(32.0)
    assert check_k(nav).ok
    _, why = descend_ratio(nav, np.array([0.0616, 0.01716]))
    assert why == "goal"


def test_a_reported_minimum_is_a_critical_point_with_a_positive_hessian():
    nav = scenario_from_dict(random_scenario(18)).with_k(4.0)
    found = check_k(nav)
    assert not found.ok
    for x, y in found.spurious_minima:
        _, grad, hess, gscale, _ = ratio_terms(nav, np.array([x, y]))
        assert np.linalg.norm(grad) <= 1e-9 * gscale  # CRITICAL_RTOL
        assert np.linalg.eigvalsh(hess)[0] > 0
        # and phi itself is higher on a ring 0.2 mm around it (phi increases with L)
        ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.c_[x + 2e-4 * np.cos(ang), y + 2e-4 * np.sin(ang), np.full(16, nav.goal[2])]
        assert np.all(nav.log_value(ring) > nav.log_value(np.array([x, y, nav.goal[2]])))


def test_ratio_derivatives_match_central_differences():
    # Central differences with step h (normalised units) err by O(h^2) times the third
    # derivative, ~1e-8 relative at h = 1e-5 with the nearest wall >= 0.1 away, and by
    # eps / h ~ 1e-11 from rounding: a relative tolerance of 1e-6 covers both with margin.
    nav = scenario_from_dict(random_scenario(18)).with_k(7.0)
    rho = nav.world.free_radius
    rng = np.random.default_rng(1)
    h = 1e-5
    for p in nav.world.sample_free(rng, 5, margin=0.1 * rho):
        _, grad, hess, _, _ = ratio_terms(nav, p)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h * rho
            hi, lo = ratio_terms(nav, p + e), ratio_terms(nav, p - e)
            assert (hi[0] - lo[0]) / (2 * h) == pytest.approx(grad[i], rel=1e-6, abs=1e-6)
            np.testing.assert_allclose((hi[1] - lo[1]) / (2 * h), hess[:, i], rtol=1e-6,
                                       atol=1e-6 * np.abs(hess).max())


# --- the largest k (issue 26 item 1) ----------------------------------------------------------

def _short(k: str) -> dict:
    from controllers.scenario import read_toml

    data = read_toml(ROOT / "scenarios" / "short.toml")
    data["navigation"]["k"] = float(k)
    return data


def test_k_bound_is_the_smaller_of_the_step_layer_and_float64():
    from controllers.navcheck import FLOAT_BITS, STEP_LAYER, k_max

    # short.toml: rho = 60 - 12 mm, step = 10 mm/s x 10 ms; its barrier bound is the smaller.
    rho, step = 0.048, 0.01 * 0.01
    assert k_max(rho, [0.012], (0.01, 0.01, 0.5), 0.01) == pytest.approx(STEP_LAYER * rho / step)
    # A tiny step leaves the float bound: G = 4 + 4 (L / rho)^2 for one robot.
    g = 4 + 4 * (0.012 / rho) ** 2
    assert k_max(rho, [0.012], (1e-9, 1e-9, 0.5), 0.01) == pytest.approx(FLOAT_BITS / np.log2(g))
    # Every k of the ladder the shipped scenarios can pick is within the bound.
    assert k_max(rho, [0.012], (0.01, 0.01, 0.5), 0.01) > K_LADDER[-1]


@pytest.mark.parametrize("k", ["1e6", "1e300", "241"])
def test_a_k_above_the_bound_is_refused_at_load_in_one_line(k):
    from controllers import ScenarioError

    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(_short(k))
    msg = str(exc.value)
    assert msg.startswith(f"navigation.k = {float(k):g} is too large")
    assert "1 <= k <= 240" in msg and "\n" not in msg


def test_the_bound_itself_is_accepted():
    assert scenario_from_dict(_short("240")).navigation.k == 240.0


def test_a_team_k_above_the_bound_is_refused_in_one_line(tmp_path, capsys):
    text = (ROOT / "scenarios" / "swap3.toml").read_text().replace("k = 3.0", "k = 1e300")
    path = tmp_path / "team.toml"
    path.write_text(text)
    rc = main(["navigate", "--model", "kinematic", "--scenario", str(path),
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "navigation.k = 1e+300 is too large" in err and "1 <= k <= 230" in err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()
