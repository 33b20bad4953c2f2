"""The Gymnasium environment: the checker, seeding, vector copies, the controller as a policy
(against `stickslip navigate --model physics`), termination, rendering, and its input checks."""

from __future__ import annotations

import dataclasses
import functools
import json
import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from stickslip_mj.apps import env as E  # noqa: E402
from stickslip_mj.cli import main  # noqa: E402
from stickslip_mj.closed_loop.scenario import load_scenario  # noqa: E402
from stickslip_mj.core import resources  # noqa: E402
from stickslip_mj.core.errors import UserError  # noqa: E402

SHORT = "physics_short"  # 12 mm to go past one obstacle; 10 ms periods of 5000 steps


def make(**kw):
    return gymnasium.make(E.ENV_ID, **{"scenario": SHORT, "t_end": 0.05, **kw})


@pytest.mark.parametrize("kw", [dict(), dict(action="drive", velocity=True)],
                         ids=["velocity", "drive+velocity-observation"])
def test_gymnasium_env_checker_passes(kw):
    env = make(**kw)
    check_env(env.unwrapped, skip_render_check=True)  # rendering: test_render_*, needs EGL
    env.close()


def test_same_seed_same_bits_and_another_seed_another_start():
    # The camera's noise comes from the episode's seed too: the analytic camera and the filter
    # of paper_experiment (its rendered camera needs EGL).
    sc = load_scenario("paper_experiment")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, kind="analytic"))
    env = gymnasium.make(E.ENV_ID, scenario=sc, sensing="camera", velocity=True, t_end=0.1)

    def episode(seed):
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        out = [obs, info["pose"]]
        for _ in range(3):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            out += [obs, np.array(r), info["pose"], info["u"]]
        return out

    a, b, c = episode(5), episode(5), episode(6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[1], c[1])  # another random start
    # The observation is the filter's, not the true pose (the camera is noisy).
    assert not np.array_equal(a[0][:3], a[1])
    env.close()


def test_favoured_policy_reproduces_stickslip_navigate_physics(tmp_path, capsys):
    t_end = 0.3
    scenario = resources.scenario_path(SHORT)
    assert main(["navigate", "--model", "physics", "--controller", "favoured", "--scenario",
                 str(scenario), "--t-end", str(t_end), "--out", str(tmp_path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    log = np.load(s["trajectory"].replace(".npz", "_control.npz"))

    env = make(t_end=t_end)
    env.reset(seed=1)  # an episode first: a reset must leave nothing of it behind
    for _ in range(2):
        env.step(env.action_space.sample())
    policy = E.ControllerPolicy(env, "favoured")
    obs, info = env.reset(options={"start": "scenario"})
    poses, us, done = [info["pose"]], [], False
    while not done:
        obs, _, term, trunc, info = env.step(policy(obs))
        poses.append(info["pose"])
        us.append(info["u"])
        done = term or trunc
    assert trunc and not term and len(poses) == len(log["t"])
    # The same code steps the same period (ClosedLoop): the same bits at every control instant
    # of the control log, the resolution at which the loop records what it was given and did.
    # The policy's request goes through u / u_max and back through * u_max; on this run that
    # returns u's bits, which the second assertion checks.
    np.testing.assert_array_equal(np.array(poses), log["q"])
    np.testing.assert_array_equal(np.array(us), log["u"][:-1])
    env.close()


def test_vector_env_of_two_copies_runs():
    fn = functools.partial(gymnasium.make, f"stickslip_mj.apps.env:{E.ENV_ID}", scenario=SHORT,
                           t_end=0.05)
    venv = gymnasium.vector.AsyncVectorEnv([fn, fn], context="spawn")
    try:
        obs, _ = venv.reset(seed=[1, 2])
        assert obs.shape == (2, 6) and not np.array_equal(obs[0], obs[1])
        for _ in range(2):
            obs, reward, term, trunc, _ = venv.step(venv.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(reward).all()
        assert venv.single_observation_space.contains(obs[0])
    finally:
        venv.close()


# Termination, collision and reward are the environment's on both tiers (model="surrogate":
# tests/apps/test_env_surrogate.py); these tests run on both.
MODELS = pytest.mark.parametrize("model", E.MODELS)


@MODELS
def test_collision_terminates_with_the_penalty(model):
    # physics_short's obstacle: centre (20, 10) mm, radius 3 mm. The start is 0.1 mm outside
    # the inflated obstacle (world robot radius 14 mm), so the 13 mm bumper is 1.1 mm from it;
    # full speed along +x (25.4 mm/s, 0.254 mm a period) touches it in the 5th period
    # (4.33 periods of motion, read at the periods' ends on the surrogate, which is at speed at
    # once); the physics needs about 19 ms (mu g) to reach speed from rest: up to 2 more.
    env = make(t_end=0.2, model=model)
    obs, info = env.reset(options={"start": [0.020 - 0.003 - 0.0141, 0.010, 0.0]})
    steps, term, trunc = 0, False, False
    while not (term or trunc) and steps < 20:
        obs, reward, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        steps += 1
    assert term and info["collided"] and (steps == 5 if model == "surrogate" else steps <= 7)
    penalty = env.unwrapped.collision_penalty
    assert penalty == 120.0  # the workspace diameter in mm
    assert reward < -penalty + 1.0  # a period's progress is well under 1 mm
    with pytest.raises(UserError, match="call reset"):
        env.step(np.zeros(3))
    env.close()


@MODELS
def test_reaching_the_goal_terminates_and_is_rewarded(model):
    env = make(t_end=0.2, model=model)
    policy = E.ControllerPolicy(env)
    obs, info = env.reset(options={"start": [0.0004, 0.0, 0.0]})
    d0, total = info["distance"], 0.0
    for _ in range(20):
        obs, reward, term, trunc, info = env.step(policy(obs))
        total += reward
        if term or trunc:
            break
    assert term and not info["collided"] and info["distance"] <= 1e-4
    # The reward is the progress in mm, summed: the distance covered.
    assert total == pytest.approx((d0 - info["distance"]) / 1e-3, rel=1e-9)


def test_truncated_at_t_end_and_the_drive_action_moves_the_robot():
    env = make(t_end=0.03, action="drive", velocity=True)
    obs, info = env.reset(options={"start": [-0.005, 0.0, 0.0]})
    x0 = info["pose"][0]
    ends = []
    for _ in range(3):  # x stepping at 1200 Hz and the rated amplitude; y and theta at 0 V
        obs, _, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0, 1.0, -1.0, -1.0]))
        ends.append((term, trunc))
    assert ends == [(False, False), (False, False), (False, True)]
    assert info["t"] == pytest.approx(0.03)
    # Body x is world x at theta = 0; the observed velocity is the last period's.
    assert info["pose"][0] - x0 > 1e-4
    assert obs[6] > 0 and abs(obs[6]) > 10 * abs(obs[7])
    env.close()


@pytest.mark.parametrize("kw,needle", [
    (dict(action="torque"), "action 'torque'"),
    (dict(sensing="lidar"), "sensing 'lidar'"),
    (dict(render_mode="human"), "render_mode 'human'"),
    (dict(sensing="camera"), "[camera]"),
    (dict(scenario="no_such_scenario"), "no_such_scenario"),
    (dict(t_end=float("nan")), "t_end"),
    (dict(collision_penalty=-1.0), "collision_penalty"),
])
def test_bad_settings_are_refused_in_one_line(kw, needle):
    with pytest.raises(UserError) as exc:
        E.NavigateEnv(**{"scenario": SHORT, **kw})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_bad_resets_and_actions_are_refused_in_one_line():
    env = make()
    for options, needle in [({"begin": 1}, "'begin'"), ({"start": "anywhere"}, "'anywhere'"),
                            ({"start": [0.020, 0.010, 0.0]}, "not free")]:
        with pytest.raises(UserError, match="start|begin") as exc:
            env.reset(options=options)
        assert needle in str(exc.value) and "\n" not in str(exc.value)
    env.reset(seed=0)
    for action in (np.zeros(2), np.array([np.nan, 0.0, 0.0])):
        with pytest.raises(UserError, match="3 finite numbers"):
            env.step(action)
    env.close()


def test_the_package_imports_without_gymnasium_and_the_env_names_the_extra():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "import stickslip_mj, stickslip_mj.cli, stickslip_mj.closed_loop.loop\n"
            "import stickslip_mj.apps.env\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 1
    last = p.stderr.strip().splitlines()[-1]
    assert last == ("ImportError: stickslip_mj.apps.env needs gymnasium, which is not installed: "
                    "pip install 'stickslip_mj[rl]'")


@pytest.mark.egl
def test_render_shows_the_robot_where_the_projection_says(egl):
    env = make(render_mode="rgb_array", width=240, height=240)
    images, pixels = [], []
    for start in ([0.0, 0.012, 0.2], [0.0, -0.03, 0.0]):
        _, info = env.reset(options={"start": start})
        images.append(env.render())
        proj = env.unwrapped._renderer.projection
        pixels.append(np.rint(proj.project(np.array([[*info["pose"][:2], 0.0]]))[0]).astype(int))
    for img in images:
        assert img.shape == (240, 240, 3) and img.dtype == np.uint8 and img.std() > 10
    # The brass platform covers its centre's pixel (red well above blue); with the robot 42 mm
    # away the same pixel shows the plate.
    for k in range(2):
        (c, r), other = pixels[k], images[1 - k]
        assert int(images[k][r, c, 0]) - int(images[k][r, c, 2]) > 60
        assert int(other[r, c, 0]) - int(other[r, c, 2]) < 30
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env_render_passive_checker(env.unwrapped)
    env.close()
    env.close()  # closing twice is allowed
