"""Scenarios of several robots (``[[robots]]``): parsing, refusals, the kinematic CLI, figures."""

import json
from pathlib import Path

import numpy as np
import pytest

from controllers import (
    FavouredController,
    Scenario,
    ScenarioError,
    WholeSpaceController,
    read_toml,
    scenario_from_dict,
)
from stickslip_mj.cli import main
from stickslip_mj.closed_loop.scenario import (
    PhysicsScenario,
    RobotPhysics,
    load_scenario,
)

ROOT = Path(__file__).resolve().parents[2]
SWAP3 = ROOT / "scenarios" / "swap3.toml"
MICRON5 = ROOT / "scenarios" / "micron5.toml"
SHORT = ROOT / "scenarios" / "short.toml"

# Two 8 mm robots in a 60 mm disc with one obstacle at the top; a good layout and its variants.
WORLD = """
[workspace]
center = [0.0, 0.0]
radius = 0.06

[[obstacles]]
center = [0.0, 0.02]
radius = 0.005
"""


def robots_toml(*robots):
    """``[[robots]]`` tables from (radius, start, goal[, extra lines]) tuples."""
    out = []
    for r in robots:
        radius, start, goal = r[:3]
        out.append(f"[[robots]]\nradius = {radius}\nstart = {list(start)}\ngoal = {list(goal)}\n"
                   + (r[3] if len(r) > 3 else ""))
    return "\n".join(out)


GOOD = ((0.008, (-0.03, -0.02, 0.0), (0.03, -0.02, 0.0)),
        (0.008, (0.03, -0.02, 0.0), (-0.03, -0.02, 0.0)))


def write(tmp_path, text, name="multi.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- parsing -----------------------------------------------------------------------------------


def test_shipped_swap3_and_micron5_parse_on_both_halves():
    swap = scenario_from_dict(read_toml(SWAP3), name="swap3")
    assert isinstance(swap, Scenario) and swap.is_team and swap.n_robots == 3
    assert swap.world.radii == (0.014,) * 3 and swap.navigation.k == 3.0
    assert swap.controller.shaping == "log"
    # Each robot goes to the opposite point of the ring; robot 0's start is 1 mm off it, which
    # breaks the mirror symmetry about x = 0 that stalls the exact layout (docs/navigation.md).
    np.testing.assert_allclose(swap.goals[1:, :2], -swap.starts[1:, :2])
    assert swap.starts[0, 0] == 0.001 and swap.goals[0, 0] == 0.0
    micron = scenario_from_dict(read_toml(MICRON5))
    assert micron.n_robots == 5 and micron.world.radii == (0.0085,) * 5
    # The goals are the starts' places, two along (robot 0's start moved 1 mm off the ring).
    np.testing.assert_allclose(micron.goals[:, :2], np.roll(micron.starts, -2, axis=0)[:, :2],
                               atol=0.001 + 1e-12)
    phys = load_scenario("swap3", teams=True)
    assert isinstance(phys, PhysicsScenario) and phys.name == "swap3"
    assert phys.robot_physics == (RobotPhysics("as-built", None),) * 3
    np.testing.assert_array_equal(phys.starts, swap.starts)


def test_controllers_are_built_from_the_shared_settings():
    scen = scenario_from_dict(read_toml(SWAP3))
    nav = scen.navigation_function()
    fav = scen.make_controller("favoured", nav)
    ws = scen.make_controller("whole-space", nav)
    assert isinstance(fav, FavouredController) and isinstance(ws, WholeSpaceController)
    np.testing.assert_array_equal(fav.u_max, np.tile(scen.controller.u_max, (3, 1)))
    with pytest.raises(ScenarioError, match="controller must be one of"):
        scen.make_controller("quantum", nav)


def test_per_robot_preset_and_seed_go_to_the_physics(tmp_path):
    text = WORLD + robots_toml(GOOD[0] + ('preset = "as-built"\nseed = 7\n',),
                               GOOD[1] + ('preset = "nominal"\n',))
    scen = load_scenario(write(tmp_path, text), teams=True)
    assert scen.robot_physics == (RobotPhysics("as-built", 7), RobotPhysics("nominal", None))
    # A build seed draws an as-built robot's imperfections: not the nominal robot's.
    bad = WORLD + robots_toml(GOOD[0] + ('preset = "nominal"\nseed = 7\n',), GOOD[1])
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.seed draws an as-built robot"):
        load_scenario(write(tmp_path, bad), teams=True)
    # Alone, the controllers half passes over the keys it does not read; told which keys are
    # its caller's (here none), it refuses every other.
    alone = scenario_from_dict(read_toml(tmp_path / "multi.toml"))
    assert alone.world.radii == (GOOD[0][0], GOOD[1][0])
    with pytest.raises(ScenarioError, match=r"unknown key robots\[0\]\.preset"):
        scenario_from_dict(read_toml(tmp_path / "multi.toml"), robot_keys=())


def test_single_robot_files_are_unchanged():
    single = load_scenario(SHORT)
    assert isinstance(single, PhysicsScenario) and not single.is_team
    assert repr(single) == repr(load_scenario(SHORT, teams=True))
    assert isinstance(scenario_from_dict(read_toml(SHORT), name="short"), Scenario)
    # A caller that runs one robot (every command but navigate) refuses a team, one line.
    with pytest.raises(ScenarioError, match="several robots") as err:
        load_scenario(SWAP3)
    assert "\n" not in str(err.value)


def test_a_lone_robots_table_is_the_robot_table_bit_for_bit(tmp_path):
    """One ``[[robots]]`` table is a team of one: the one robot's world, function and run."""
    from controllers import simulate

    text = SHORT.read_text()
    assert "[robot]\n" in text
    lone = load_scenario(write(tmp_path, text.replace("[robot]\n", "[[robots]]\n")),
                         teams=True)
    robot = load_scenario(SHORT)
    assert not lone.is_team and repr(lone.world) == repr(robot.world)
    runs = []
    for scen in (lone, robot):
        nav, _ = scen.checked_navigation()
        runs.append(simulate(scen.world, nav, scen.make_controller("favoured", nav),
                             scen.error_model(), q0=scen.start, t_end=0.5, seed=3))
    for name in ("pose", "u", "error", "direction", "clearance"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))


# -- refusals: one line, exit 2 ----------------------------------------------------------------


BAD = {
    "overlapping starts": (
        robots_toml((0.008, (-0.03, -0.02, 0.0), GOOD[0][2]),
                    (0.008, (-0.02, -0.02, 0.0), GOOD[1][2])),
        "robots[1].start [-0.02, -0.02, 0.0] overlaps robots[0].start"),
    "identical goals": (
        robots_toml((0.008, GOOD[0][1], (0.0, -0.03, 0.0)),
                    (0.008, GOOD[1][1], (0.0, -0.03, 0.0))),
        "robots[1].goal [0.0, -0.03, 0.0] has the same position as robots[0].goal"),
    "goal in an obstacle": (
        robots_toml((0.008, GOOD[0][1], (0.0, 0.02, 0.0)), GOOD[1]),
        "robots[0].goal [0.0, 0.02, 0.0] is not free"),
    "goal outside the workspace": (
        robots_toml(GOOD[0], (0.008, GOOD[1][1], (0.1, 0.0, 0.0))),
        "robots[1].goal [0.1, 0.0, 0.0] is not free"),
    "robots that cannot fit": (  # 10 x 20^2 mm^2 > 60^2 mm^2 (its own world, no obstacle)
        "[workspace]\ncenter = [0.0, 0.0]\nradius = 0.06\n"
        + robots_toml(*[(0.02, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * 10),
        "cover more area than workspace.radius"),
    "a robot larger than the workspace": (
        robots_toml(GOOD[0], (0.07, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),
        "robots[1].radius 0.07 m leaves no room"),
    "an unknown key": (robots_toml(GOOD[0] + ("colour = 3\n",), GOOD[1]),
                       "unknown key robots[0].colour"),
    "a missing goal": ("[[robots]]\nradius = 0.008\nstart = [0.0, 0.0, 0.0]\n",
                       "missing robots[0].goal"),
    "a bad preset": (robots_toml(GOOD[0] + ('preset = "gold"\n',), GOOD[1]),
                     "robots[0].preset must be one of"),
    "a bad seed": (robots_toml(GOOD[0], GOOD[1] + ("seed = -1\n",)),
                   "robots[1].seed must be an integer >= 0"),
    "both [robot] and [[robots]]": (
        "[robot]\nradius = 0.008\nstart = [0.0, -0.03, 0.0]\ngoal = [0.0, -0.04, 0.0]\n"
        + robots_toml(*GOOD), "not both"),
    "robots not an array of tables": ("robots = [1, 2]\n", "array of tables [[robots]]"),
    "no robots": ("robots = []\n", "at least one [[robots]]"),
    "the physics' favoured set": (
        robots_toml(*GOOD) + '\n[controller]\ndirections = "physics"\n',
        "controller.directions = \"physics\" is one robot's"),
}


def test_a_team_takes_the_one_robots_directions_and_saturation():
    """``directions`` (a set) and ``saturation`` mean for a team what they mean for one robot.

    Each robot's favoured command lies along one direction of the set (cone directions give
    two or three non-zero components, which the axes never do), and the hard clip lets a
    robot far from its goal ask its full speed along that direction, which eq. (5)'s
    ``x / (a + x)`` never reaches (Corollary 1: strictly below u_max).
    """
    dirs = "[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 0]]"
    text = WORLD + robots_toml(*GOOD) + f'\n[controller]\ndirections = {dirs}\n'
    own = scenario_from_dict(read_toml_text(text))
    clip = scenario_from_dict(read_toml_text(text + 'saturation = "clip"\na = 1e-6\n'))
    q = own.starts[None]
    for scen in (own, clip):
        fav = scen.make_controller("favoured", scen.with_k(4.0))
        assert len(fav.directions.vectors) == 7 and fav.table.u_max.shape == (2, 7)
        u, k = fav.commands(q)
        n_k = fav.table.normals[k[0]]  # (2, 3): each robot's chosen direction
        # u_i is a multiple of its chosen normal (exactly zero where the normal is)
        assert np.all((u[0] == 0) == (n_k == 0))
    # Clipped, a robot far from its goal (|p_k| >> a) asks u_k^max along n_k, to rounding.
    speed = np.max(np.abs(u[0]) / np.where(n_k == 0, 1.0, np.abs(n_k)), axis=1)
    np.testing.assert_allclose(speed, fav.table.u_max[[0, 1], k[0]], rtol=4 * np.finfo(float).eps)
    own_fav = own.make_controller("favoured", own.with_k(4.0))
    assert np.all(np.max(np.abs(own_fav.commands(q)[0][0]), axis=1)
                  < own_fav.table.u_max[[0, 1], own_fav.commands(q)[1][0]])
    assert clip.make_controller("whole-space", clip.with_k(4.0)).saturation.value == "clip"


def read_toml_text(text):
    """Parsed TOML of a scenario text."""
    import tomllib

    return tomllib.loads(text)


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_gives_one_line_and_exit_2(tmp_path, capsys, case):
    text, needle = BAD[case]
    # A bare key must come before the first table, or TOML puts it in that table.
    if text.startswith("[workspace]"):
        path = write(tmp_path, text)
    else:
        path = write(tmp_path, text + WORLD if text.startswith("robots =") else WORLD + text)
    rc = main(["navigate", "--scenario", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2, case
    assert err.startswith("stickslip navigate: error:") and needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_the_physics_model_runs_several_robots_in_one_scene(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["navigate", "--model", "physics", "--scenario", "swap3", "--t-end", "0.05",
               "--out", str(out), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == "physics" and len(summary["robots"]) == 3
    assert summary["collided"] is False and summary["min_pairwise_clearance_m"] > 0
    names = sorted(p.name for p in out.iterdir())
    stem = "swap3_physics_favoured"
    assert {f"{stem}.npz", *(f"{stem}_robot{i}.npz" for i in range(3))} <= set(names)
    assert summary["trajectory"] == str(out / f"{stem}.npz")


def test_the_physics_refuses_robot_discs_smaller_than_their_platform(tmp_path, capsys):
    # micron5's 8.5 mm robots are MiCRoN's; the shipped presets' platform is 13 mm in radius.
    rc = main(["navigate", "--model", "physics", "--scenario", "micron5", "--t-end", "0.01",
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "robots[0].radius = 0.0085 m is smaller than" in err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_several_robots_refuse_a_preset_option(tmp_path, capsys):
    rc = main(["navigate", "--model", "physics", "--scenario", "swap3", "--preset", "nominal",
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "--preset is not accepted with several robots" in err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


# -- the kinematic command ---------------------------------------------------------------------


@pytest.mark.parametrize("controller", ["favoured", "whole-space"])
def test_kinematic_swap3_json_and_files(tmp_path, capsys, controller):
    rc = main(["navigate", "--model", "kinematic", "--controller", controller,
               "--scenario", "swap3", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "kinematic" and out["controller"] == controller
    assert len(out["robots"]) == 3
    for robot in out["robots"]:
        assert {"final_distance_m", "time_to_100um_s", "collided", "min_clearance_m"} <= set(robot)
        # The shipped swap arrives without contact under both laws (the scenario's comment).
        assert robot["collided"] is False and robot["time_to_100um_s"] is not None
        assert robot["final_distance_m"] <= 1e-4 and robot["min_clearance_m"] > 0
    assert out["collided"] is False
    data = np.load(out["trajectory"])
    n = len(data["t"])
    assert data["q"].shape == (n, 3, 3) and data["pairwise_clearance"].shape == (n, 3)
    assert data["pairs"].tolist() == [[0, 1], [0, 2], [1, 2]]
    assert out["min_pairwise_clearance_m"] == pytest.approx(data["pairwise_clearance"].min(),
                                                            rel=1e-12)
    assert out["min_pairwise_clearance_m"] > 0
    np.testing.assert_allclose(np.linalg.norm(data["q"][-1, :, :2] - data["goal"][:, :2], axis=1),
                               [r["final_distance_m"] for r in out["robots"]], rtol=1e-12)
    assert len(out["figures"]) == 3 and all(Path(f).stat().st_size > 1000 for f in out["figures"])
    assert not list(tmp_path.glob(".*"))


def test_one_robot_in_robots_tables_and_the_seed(tmp_path, capsys):
    path = write(tmp_path, WORLD + robots_toml(GOOD[0]) + "\n[simulation]\nt_end = 1.0\n")
    runs = []
    for seed, out in (("4", "a"), ("4", "b"), ("5", "c")):
        assert main(["navigate", "--scenario", str(path), "--seed", seed, "--json",
                     "--out", str(tmp_path / out)]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    # A lone [[robots]] table is a team of one: one robot's summary (no per-robot list).
    assert "robots" not in runs[0] and "min_pairwise_clearance_m" not in runs[0]

    def numbers(run):
        return [run[k] for k in ("final_distance_m", "final_heading_error_rad", "min_clearance_m")]

    assert runs[0]["seed"] == 4 and numbers(runs[0]) == numbers(runs[1])  # equal seeds
    assert numbers(runs[2]) != numbers(runs[0])  # the error draws depend on the seed


def test_kinematic_human_output(tmp_path, capsys):
    assert main(["navigate", "--scenario", str(SWAP3), "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "3 of 3 robots within 100 um" in text and "no collision" in text


def test_single_robot_json_keeps_its_shape(tmp_path, capsys):
    assert main(["navigate", "--scenario", str(SHORT), "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "robots" not in out and "min_pairwise_clearance_m" not in out
    assert isinstance(out["final_distance_m"], float)


# -- figures -----------------------------------------------------------------------------------


def test_multi_figures_draw_every_robot_in_its_colour_with_its_goal():
    from controllers import simulate_multi
    from stickslip_mj.figures.navigation import multi_navigation_figures, robot_colour

    scen = scenario_from_dict(read_toml(MICRON5))
    nav = scen.navigation_function()
    res = simulate_multi(nav, scen.make_controller("favoured", nav), None,
                         q0=scen.starts, t_end=0.5)
    figs = multi_navigation_figures(scen.world, res, "kinematic_favoured")
    assert set(figs) == {"fig5_trajectories", "fig6_distance", "fig7_actuations"}
    (ax,) = figs["fig5_trajectories"].axes
    paths = [line for line in ax.lines if line.get_label().startswith("robot")]
    assert [p.get_color() for p in paths] == [robot_colour(i) for i in range(5)]
    assert len({robot_colour(i) for i in range(5)}) == 5
    stars = [line for line in ax.lines if line.get_marker() == "*"]
    np.testing.assert_allclose([s.get_xydata()[0] for s in stars], scen.goals[:, :2] * 1e3)
    assert [s.get_color() for s in stars] == [robot_colour(i) for i in range(5)]
    assert len(figs["fig6_distance"].axes[0].lines) == 5
    assert len(figs["fig7_actuations"].axes) == 10  # a panel and its twin per robot
