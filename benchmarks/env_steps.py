"""Gymnasium environment steps per second against the closed loop's own stepping, in one run.

Both step the same ClosedLoop: `run_closed_loop` with the favoured controller, and
StickSlip/Navigate-v0 with the same controller as its policy (ControllerPolicy), from the
scenario's start, one robot, one thread, the same number of control periods. They alternate
period by period (the environment steps in the loop's progress callback), so that both see the
same load of a shared machine; the medians over ``--repeats`` runs are compared. Both timings
include the episode's start (the loop builds its batch, the environment resets its own) and the
loop's results; neither includes compiling the model. A random policy's steps are timed too:
another motion, so another cost of the physics, not an overhead.

    python benchmarks/env_steps.py [--scenario physics_short] [--t-end S] [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium

from stickslip_mj.closed_loop.episodes import make_controllers, physics_parts
from stickslip_mj.closed_loop.loop import run_closed_loop
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.env import ENV_ID, ControllerPolicy


def interleaved(sc, parts, env, policy) -> tuple[float, float, int]:
    """run_closed_loop and the environment, one period each in turn: (loop s, env s, periods).

    The environment steps inside the loop's progress callback, so both see the same load of
    the (shared) machine; the loop's time is the wall time outside the callback.
    """
    ctrl = make_controllers(sc, ["favoured"], parts.setup.u_max,
                            parts.setup.settings.control_period)
    clock = {"env": 0.0, "inside": 0.0, "steps": 0}
    policy.reset()
    t = time.perf_counter()
    state = {"obs": env.reset(options={"start": "scenario"})[0]}
    clock["env"] += time.perf_counter() - t

    def step_env(_share: float) -> None:
        t = time.perf_counter()
        state["obs"] = env.step(policy(state["obs"]))[0]
        clock["steps"] += 1
        dt = time.perf_counter() - t
        clock["env"] += dt
        clock["inside"] += dt

    t = time.perf_counter()
    (res,) = run_closed_loop([parts.built], ctrl, [parts.inverse], world=sc.world,
                             start=sc.start, goal=sc.goal, settings=parts.setup.settings,
                             nthread=1, progress=step_env)
    loop = time.perf_counter() - t - clock["inside"]
    assert clock["steps"] == len(res.t) - 1
    return loop, clock["env"], clock["steps"]


def time_random(env, seed: int) -> tuple[float, int]:
    t = time.perf_counter()
    env.action_space.seed(seed)
    env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        done = terminated or truncated
    return time.perf_counter() - t, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="physics_short")
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    parts = physics_parts(sc, t_end=args.t_end)
    env = gymnasium.make(ENV_ID, scenario=sc, t_end=args.t_end, nthread=1)
    policy = ControllerPolicy(env, "favoured")
    loop_s, env_s = [], []
    for _ in range(args.repeats):
        loop, env_wall, n_loop = interleaved(sc, parts, env, policy)
        loop_s.append(loop / n_loop)
        env_s.append(env_wall / n_loop)
    n_env = n_loop
    wall, n_rand = time_random(env, seed=0)
    env.close()
    period = parts.setup.settings.control_period
    loop_m, env_m = statistics.median(loop_s), statistics.median(env_s)
    print(f"{sc.name}, one robot, one thread, control period {period * 1e3:g} ms "
          f"({round(period / parts.built.model.opt.timestep)} timesteps), "
          f"{n_loop} periods, interleaved period by period, median of {args.repeats} runs")
    print(f"{'stepping':>34s} | {'periods':>7s} | {'wall ms/period':>14s} | "
          f"{'steps/s':>7s} | {'RTF':>5s}")
    rows = [("run_closed_loop, favoured", n_loop, loop_m),
            ("env + favoured ControllerPolicy", n_env, env_m),
            ("env + random policy", n_rand, wall / n_rand)]
    for name, n, per in rows:
        print(f"{name:>34s} | {n:7d} | {per * 1e3:14.1f} | {1 / per:7.2f} | "
              f"{period / per:5.3f}")
    print(f"environment overhead over the loop (favoured, medians): {env_m / loop_m - 1:+.1%}; "
          f"spread of the loop's repeats {min(loop_s) * 1e3:.1f}-{max(loop_s) * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
