"""Sphere worlds and scenario files: valid ones load, invalid ones are refused in one line."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import Disc, ScenarioError, SphereWorld, random_world
from controllers.world import MAX_OBSTACLES, _first_overlaps, _first_overlaps_dense
from stickslip_mj.closed_loop.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper_sim.toml"


def paper_dict():
    return tomllib.loads(PAPER.read_text())


def test_paper_scenario_loads_with_the_brief_dimensions():
    s = load_scenario(PAPER)
    assert s.world.robot_radius == 0.014  # the 26 mm platform plus 1 mm
    assert len(s.world.obstacles) == 3
    assert all(0.004 <= ob.radius <= 0.008 for ob in s.world.obstacles)
    assert s.controller.u_max == (0.01, 0.01, 0.5)
    d = np.linalg.norm(s.start[:2] - s.goal[:2])
    assert 0.035 < d < 0.045
    # The straight segment start -> goal crosses an inflated obstacle, so the path must bend.
    seg = np.linspace(s.start[:2], s.goal[:2], 1001)
    assert np.any(~s.world.is_free(seg))


def test_clearance_closed_form():
    w = SphereWorld(Disc((0.0, 0.0), 0.06), (Disc((0.02, 0.0), 0.005),), 0.012)
    # Origin: 60 - 12 = 48 mm to the boundary, 20 - 5 - 12 = 3 mm to the obstacle.
    assert w.clearance(np.array([0.0, 0.0])) == pytest.approx(0.003, abs=1e-15)
    # (-0.04, 0): boundary gap 48 - 40 = 8 mm, obstacle gap 60 - 17 = 43 mm.
    assert w.clearance(np.array([-0.04, 0.0])) == pytest.approx(0.008, abs=1e-15)


def test_clearance_at_is_clearance_of_one_position():
    w = load_scenario(PAPER).world
    p = np.random.default_rng(0).uniform(-0.07, 0.07, (200, 2))
    one = np.array([w.clearance_at(x, y) for x, y in p])
    # math.hypot against np.linalg.norm on gaps of at most ~0.1 m: both are within 2 ulp
    # (1.4e-17 m each) of the exact distance; 1e-16 m leaves a few ulp more.
    np.testing.assert_allclose(one, w.clearance(p), rtol=0, atol=1e-16)


def _with(mutate):
    d = paper_dict()
    mutate(d)
    return d


BAD = {
    "overlapping obstacles": (
        lambda d: d["obstacles"][1].update(center=[0.0, -0.01]),
        "obstacles[1] and obstacles[0] overlap",
    ),
    "obstacle at the boundary": (
        lambda d: d["obstacles"][0].update(center=[0.0, 0.035]),
        "obstacles[0]",
    ),
    "start not free": (lambda d: d["robot"].update(start=[0.0, 0.024, 0.0]), "robot.start"),
    "goal not free": (lambda d: d["robot"].update(goal=[0.059, 0.0, 0.0]), "robot.goal"),
    "negative obstacle radius": (
        lambda d: d["obstacles"][2].update(radius=-0.001),
        "obstacles[2].radius",
    ),
    "zero workspace radius": (lambda d: d["workspace"].update(radius=0.0), "workspace.radius"),
    "NaN centre": (lambda d: d["obstacles"][0].update(center=[math.nan, 0.0]), "obstacles[0]"),
    "NaN start": (lambda d: d["robot"].update(start=[0.0, math.inf, 0.0]), "robot.start"),
    "robot too big": (lambda d: d["robot"].update(radius=0.07), "robot.radius"),
    "k below 1": (lambda d: d["navigation"].update(k=0.5), "navigation.k"),
    "bad argmax": (lambda d: d["controller"].update(argmax="best"), "controller.argmax"),
    "bad u_max": (lambda d: d["controller"].update(u_max=[0.01, 0.0, 0.5]), "controller.u_max"),
    "unknown key": (lambda d: d["controller"].update(speed=1.0), "controller.speed"),
    "missing goal": (lambda d: d["robot"].pop("goal"), "robot.goal"),
    "missing workspace": (lambda d: d.pop("workspace"), "[workspace]"),
    "unknown obstacle key": (lambda d: d["obstacles"][1].update(colour="red"),
                             "unknown key obstacles[1].colour"),
    "unknown workspace key": (lambda d: d["workspace"].update(centre=[0, 0]),
                              "unknown key workspace.centre"),
    "unknown robot key": (lambda d: d["robot"].update(speed=1.0), "unknown key robot.speed"),
    "integer beyond a float": (lambda d: d["workspace"].update(radius=10**400),
                               "workspace.radius must be a finite number"),
    "t_end under one period": (lambda d: d["simulation"].update(t_end=0.004),
                               "shorter than one control period"),
    "dt = 1e-300": (lambda d: d["controller"].update(dt=1e-300), "too long a run"),
    "t_end = 1e12": (lambda d: d["simulation"].update(t_end=1e12), "GB"),
    "negative u_max_cap": (lambda d: d.update(physics={"u_max_cap": [-1.0, 0.01, 0.5]}),
                           "physics.u_max_cap"),
    "NaN u_max_cap": (lambda d: d.update(physics={"u_max_cap": [math.nan, 0.01, 0.5]}),
                      "physics.u_max_cap"),
    "control period not whole records": (
        lambda d: d.update(physics={"control_period": 0.0100001}), "physics.control_period"),
    "physics t_end under one period": (lambda d: d.update(physics={"t_end": 0.001}),
                                       "physics.t_end"),
    "unknown preset": (lambda d: d.update(physics={"preset": "ideal"}), "physics.preset"),
    "camera noise beyond the workspace": (
        lambda d: d.update(camera={"sigma_xy": 1.0}), "camera.sigma_xy must be at most 0.06"),
    "heading length beyond the workspace": (
        lambda d: d["navigation"].update(heading_length=1e300), "navigation.heading_length"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenarios_are_refused_in_one_line_naming_the_element(case):
    mutate, needle = BAD[case]
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_with(mutate))
    msg = str(info.value)
    assert needle in msg
    assert "\n" not in msg


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[workspace\nradius = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    nan = tmp_path / "nan.toml"
    nan.write_text(PAPER.read_text().replace("radius = 0.060", "radius = nan"))
    with pytest.raises(ScenarioError, match="workspace.radius"):
        load_scenario(nan)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 4))
def test_random_worlds_are_valid_and_sample_free_points(seed, n):
    rng = np.random.default_rng(seed)
    w = random_world(rng, n_obstacles=n, obstacle_radius=(0.002, 0.005))
    p = w.sample_free(rng, 50, margin=1e-4)
    assert p.shape == (50, 2)
    assert np.all(w.clearance(p) > 1e-4)
    # Rebuilding from its parts re-runs validation (it must pass).
    SphereWorld(w.workspace, w.obstacles, w.robot_radius)


def test_u_max_cap_takes_inf_as_no_cap():
    s = scenario_from_dict(_with(lambda d: d.update(physics={"u_max_cap": [math.inf, 0.004,
                                                                          math.inf]})))
    assert s.physics.u_max_cap == (math.inf, 0.004, math.inf)


def _grid_world(m: int) -> tuple[np.ndarray, np.ndarray, float]:
    """m obstacles on a square grid of pitch 1 mm, radius 0.2 mm, robot 0.1 mm: 0.4 mm gaps."""
    side = int(math.ceil(math.sqrt(m)))
    xs = (np.arange(side) - (side - 1) / 2) * 1e-3
    c = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)[:m]
    return c, np.full(m, 2e-4), 1e-4


def test_ten_thousand_obstacles_load_and_one_more_is_refused():
    c, r, robot = _grid_world(10_000)
    ws = Disc((0.0, 0.0), 0.08)  # the grid spans +-50 mm
    obstacles = tuple(Disc(tuple(map(float, ci)), float(ri)) for ci, ri in zip(c, r, strict=True))
    w = SphereWorld(ws, obstacles, robot)
    assert len(w.obstacles) == MAX_OBSTACLES
    with pytest.raises(ScenarioError, match="more than the 10000"):
        SphereWorld(ws, (*obstacles, Disc((0.07, 0.0), 1e-4)), robot)
    # Two touching once inflated: the first pair in the order of the file is named.
    moved = list(obstacles)
    moved[5000] = Disc((obstacles[5001].center[0] - 5e-4, obstacles[5001].center[1]), 2e-4)
    with pytest.raises(ScenarioError, match=r"obstacles\[5001\] and obstacles\[5000\] overlap"):
        SphereWorld(ws, tuple(moved), robot)


def _first_overlaps_by_loops(c, r, robot):
    """The plain O(m^2) loop the world once ran, as the reference."""
    out = np.full(len(c), -1)
    for i in range(len(c)):
        for j in range(i):
            if float(np.linalg.norm(c[i] - c[j])) <= r[i] + r[j] + 2 * robot:
                out[i] = j
                break
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(0, 40), touching=st.booleans())
def test_the_overlap_check_finds_what_the_pairwise_loop_finds(seed, m, touching):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.05, 0.05, (m, 2))
    r = rng.uniform(1e-4, 1e-2, m) * rng.random() ** 3  # from sparse to heavily overlapping
    robot = float(rng.uniform(0, 3e-3))
    if touching and m > 3:  # exactly touching once inflated counts as an overlap
        c[3] = c[1] + [r[1] + r[3] + 2 * robot, 0.0]
    expected = _first_overlaps_by_loops(c, r, robot)
    first = np.flatnonzero(expected >= 0)
    for found in (_first_overlaps(c, r, robot), _first_overlaps_dense(c, r, robot)):
        if first.size:  # validation stops at the first overlapping obstacle
            k = first[0]
            assert np.array_equal(found[:k + 1], expected[:k + 1])
        else:
            assert np.all(found == -1)
    assert np.array_equal(_first_overlaps(c, r, robot), expected)  # the KD-tree finds them all

