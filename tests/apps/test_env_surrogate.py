"""The environment's surrogate tier (model="surrogate"): the physics tier's spaces, seeding, its
keyword checks, the kinematic step in closed form, and vector copies. Reaching the goal and the
bumper's collision, with their rewards, are tested on both tiers in tests/apps/test_env.py."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from stickslip_mj.apps import env as E  # noqa: E402
from stickslip_mj.core.errors import UserError  # noqa: E402
from stickslip_mj.maps.surrogate import SurrogateTable  # noqa: E402

SHORT = "physics_short"  # 12 mm to go past one obstacle (centre (20, 10) mm, radius 3 mm)


def make(**kw):
    return gymnasium.make(E.ENV_ID, **{"scenario": SHORT, "model": "surrogate", "t_end": 0.2,
                                       **kw})


def test_checker_passes_and_the_spaces_are_the_physics_tiers():
    surrogate = make(velocity=True)
    check_env(surrogate.unwrapped, skip_render_check=True)
    physics = E.NavigateEnv(scenario=SHORT, model="physics", velocity=True, t_end=0.2)
    s, p = surrogate.unwrapped, physics
    # One class: the observation, reward, termination and reset are the same code on both
    # tiers; only the loop that moves the robot differs.
    assert type(s) is type(p) is E.NavigateEnv
    assert type(s.loop).__name__ == "SurrogateLoop" and type(p.loop).__name__ == "ClosedLoop"
    assert s.observation_space == p.observation_space and s.action_space == p.action_space
    np.testing.assert_array_equal(s.u_max, p.u_max)
    assert (s.control_period, s.collision_penalty, s.loop.periods) == \
        (p.control_period, p.collision_penalty, p.loop.periods)
    # The same start draw from the same seed (the start is the environment's, not the loop's).
    _, si = s.reset(seed=3)
    _, pi = p.reset(seed=3)
    np.testing.assert_allclose(si["pose"], pi["pose"], rtol=0, atol=1e-5)  # physics settles
    p.close()
    surrogate.close()


def test_same_seed_same_bits_and_another_seed_another_episode():
    env = make(velocity=True)

    def trajectory(seed):
        """Observations, rewards and true poses of a random policy's 5 steps, (6, 14)."""
        env.action_space.seed(seed)
        rows = [np.concatenate([*env.reset(seed=seed)[:1], [0.0], np.zeros(3), np.zeros(3)])]
        for action in [env.action_space.sample() for _ in range(5)]:
            obs, r, _, _, info = env.step(action)
            rows.append(np.concatenate([obs, [r], info["pose"], info["u"]]))
        return np.array(rows)

    first = trajectory(5)
    np.testing.assert_array_equal(first, trajectory(5))
    assert not np.array_equal(first[0], trajectory(6)[0])  # another random start


def test_one_step_is_u_plus_e_of_u_held_for_a_period_in_closed_form():
    env = make()
    base = env.unwrapped
    q0 = np.array([0.0, -0.02, 0.7])
    env.reset(options={"start": q0})
    action = np.array([0.6, -0.3, 0.5])  # a mixed request: all three planes' terms count
    _, _, _, _, info = env.step(action)
    u = action * base.u_max
    v = u + base.loop.surrogate(u)  # the plain e(u) (RegularGridInterpolator), not the table
    w, T = v[2], base.control_period
    # Holding the body twist v for T from heading theta0 (omega != 0): the body-frame chord
    # (sin(wT) vx - (1 - cos(wT)) vy, (1 - cos(wT)) vx + sin(wT) vy) / w, turned by theta0.
    sw, cw = math.sin(w * T), math.cos(w * T)
    chord = np.array([sw * v[0] - (1 - cw) * v[1], (1 - cw) * v[0] + sw * v[1]]) / w
    c, s = math.cos(q0[2]), math.sin(q0[2])
    expect = q0 + [c * chord[0] - s * chord[1], s * chord[0] + c * chord[1], w * T]
    # The table reproduces e(u) to rounding (below); positions of ~0.02 m carry ulps of 3.5e-18
    # m, and v's rounding times T is ~1e-19 m: 1e-16 m is some 30 ulps.
    np.testing.assert_allclose(info["pose"], expect, rtol=0, atol=1e-16)
    np.testing.assert_array_equal(info["u"], u)
    # Within u_max (the calibrated limits) the saturation leaves u as it is.
    assert np.all(np.abs(u) <= base.parts.inverse.u_limits)


def test_the_table_is_the_surrogate_to_rounding():
    base = make().unwrapped
    lim = base.parts.inverse.u_limits
    table = SurrogateTable(base.loop.surrogate, lim)
    u = np.random.default_rng(0).uniform(-1.2, 1.2, (300, 3)) * lim
    u[:100, 1:] = 0.0  # the favoured law's single-axis requests
    ref = base.loop.surrogate(u)
    got = np.array([table.at(*r) for r in u.tolist()])
    # e(u) is exactly trilinear on the table's nodes: only the rounding of a convex combination
    # of 8 stored values differs (~1e-16 relative); a wrong cell or weight errs by the map's
    # variation over a cell, ~1e-2 relative.
    assert np.all(np.abs(got - ref).max(axis=0) <= 1e-12 * np.abs(ref).max(axis=0))


@pytest.mark.parametrize("kw,needle", [
    (dict(model="mujoco"), "model 'mujoco' is not accepted; accepted: physics, surrogate"),
    (dict(model="surrogate", action="drive"), "action='velocity' only"),
    (dict(model="surrogate", scenario="paper_experiment", sensing="camera"),
     "sensing='true' only"),
    (dict(model="surrogate", render_mode="rgb_array"), "render_mode=None only"),
])
def test_bad_models_and_what_the_surrogate_does_not_model_are_refused(kw, needle):
    with pytest.raises(UserError) as exc:
        E.NavigateEnv(**{"scenario": SHORT, **kw})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_policy_params_are_set_or_refused():
    env = make()
    policy = E.ControllerPolicy(env, params={"a": 3.0, "hysteresis": 1.2})
    assert (policy.controller.a, policy.controller.hysteresis) == (3.0, 1.2)
    for params, needle in [({"gain": 1.0}, "'gain'"), ({"hysteresis": 0.5}, "hysteresis")]:
        with pytest.raises(UserError, match=needle):
            E.ControllerPolicy(env, params=params)


def test_vector_env_on_the_surrogate_steps_as_the_single_env():
    fn = functools.partial(gymnasium.make, E.ENV_ID, scenario=SHORT, model="surrogate",
                           t_end=0.2)
    venv = gymnasium.vector.SyncVectorEnv([fn, fn])
    single = fn()
    obs, _ = venv.reset(seed=[1, 2])
    one, _ = single.reset(seed=2)
    np.testing.assert_array_equal(obs[1], one)
    actions = np.array([[0.5, 0.0, 0.0], [0.0, -0.5, 0.2]])
    for _ in range(3):
        obs, reward, term, trunc, _ = venv.step(actions)
        one, r, *_ = single.step(actions[1])
        np.testing.assert_array_equal(obs[1], one)
        assert reward[1] == r
    assert obs.shape == (2, 6) and not np.array_equal(obs[0], obs[1])
    venv.close()
