"""Gymnasium environment steps per second against the closed loop's own stepping, in one run.

Both step the same ClosedLoop: `run_closed_loop` with the favoured controller, and
StickSlip/Navigate-v0 with the same controller as its policy (ControllerPolicy), from the
scenario's start, one robot, one thread, the same number of control periods. They alternate
period by period (the environment steps in the loop's progress callback), so that both see the
same load of a shared machine; the medians over ``--repeats`` runs are compared. Both timings
include the episode's start (the loop builds its batch, the environment resets its own) and the
loop's results; neither includes compiling the model. A random policy's steps are timed too:
another motion, so another cost of the physics, not an overhead.

**Surrogate against physics** (``model="surrogate"``): the two tiers from the same start with the
same favoured ControllerPolicy, interleaved: each physics step is followed by a burst of
``--burst`` surrogate steps (an episode that ends is reset, untimed), so both see the same load.
``env.step`` alone is timed on both (the policy's call, the same on both tiers, is timed apart:
on the surrogate it costs more than the step). The ratio is of the medians per step.

**Vector environments**: ``gymnasium.vector.SyncVectorEnv`` and ``AsyncVectorEnv`` (spawn) of
two copies of each tier, random actions, autoreset; env steps per second over ``--vector-steps``
vector steps (the physics: a tenth of them), after the reset.

    python benchmarks/env_steps.py [--scenario physics_short] [--t-end S] [--repeats N]
        [--burst N] [--vector-steps N] [--skip-loop]
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time

import gymnasium

from stickslip_mj.apps.env import ENV_ID, ControllerPolicy
from stickslip_mj.closed_loop.episodes import make_controllers, physics_parts
from stickslip_mj.closed_loop.loop import run_closed_loop
from stickslip_mj.closed_loop.scenario import load_scenario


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


def tiers_side_by_side(sc, t_end: float, burst: int) -> dict:
    """Physics and surrogate env.step from the same start with the same policy, interleaved."""
    kw = dict(scenario=sc, t_end=t_end)
    phy = gymnasium.make(ENV_ID, model="physics", nthread=1, **kw)
    sur = gymnasium.make(ENV_ID, model="surrogate", **kw)
    pols = {"physics": ControllerPolicy(phy), "surrogate": ControllerPolicy(sur)}
    obs = {}
    for name, env in (("physics", phy), ("surrogate", sur)):
        pols[name].reset()
        obs[name] = env.reset(options={"start": "scenario"})[0]
    step_s = {"physics": [], "surrogate": []}
    policy_s = []
    done = False
    while not done:
        a = pols["physics"](obs["physics"])
        t = time.perf_counter()
        obs["physics"], _, term, trunc, _ = phy.step(a)
        step_s["physics"].append(time.perf_counter() - t)
        done = term or trunc
        for _ in range(burst):
            t = time.perf_counter()
            a = pols["surrogate"](obs["surrogate"])
            t1 = time.perf_counter()
            obs["surrogate"], _, term_s, trunc_s, _ = sur.step(a)
            t2 = time.perf_counter()
            policy_s.append(t1 - t)
            step_s["surrogate"].append(t2 - t1)
            if term_s or trunc_s:
                pols["surrogate"].reset()
                obs["surrogate"] = sur.reset(options={"start": "scenario"})[0]
    phy.close()
    sur.close()
    return dict(physics=statistics.median(step_s["physics"]),
                surrogate=statistics.median(step_s["surrogate"]),
                policy=statistics.median(policy_s), n_physics=len(step_s["physics"]),
                n_surrogate=len(step_s["surrogate"]))


def vector_throughput(sc_name: str, model: str, kind: str, steps: int, t_end: float) -> float:
    """Env steps per second of a 2-copy vector env (random actions, autoreset)."""
    fn = functools.partial(gymnasium.make, f"stickslip_mj.apps.env:{ENV_ID}", scenario=sc_name,
                           model=model, t_end=t_end)
    venv = (gymnasium.vector.SyncVectorEnv([fn, fn]) if kind == "sync" else
            gymnasium.vector.AsyncVectorEnv([fn, fn], context="spawn"))
    try:
        venv.action_space.seed(0)
        venv.reset(seed=[0, 1])
        actions = [venv.action_space.sample() for _ in range(steps)]
        t = time.perf_counter()
        for a in actions:
            venv.step(a)
        wall = time.perf_counter() - t
    finally:
        venv.close()
    return 2 * steps / wall


def print_tiers(sc, burst: int, t_end: float, vector_steps: int) -> None:
    r = tiers_side_by_side(sc, t_end, burst)
    print(f"\n{sc.name}: surrogate against physics, the same favoured ControllerPolicy from the "
          f"scenario's start, interleaved ({r['n_physics']} physics steps, {r['n_surrogate']} "
          f"surrogate steps in bursts of {burst}), medians")
    print(f"{'model':>10s} | {'env.step ms':>11s} | {'steps/s':>9s}")
    for name in ("physics", "surrogate"):
        print(f"{name:>10s} | {r[name] * 1e3:11.4f} | {1 / r[name]:9.0f}")
    print(f"surrogate step / physics step: 1 / {r['physics'] / r['surrogate']:.0f}; the policy's "
          f"call (the same on both tiers) {r['policy'] * 1e3:.4f} ms")
    print(f"\nvector environments, 2 copies, random actions, t_end {t_end:g} s (autoreset), "
          f"this machine's {os.cpu_count()} cores")
    print(f"{'model':>10s} | {'vector':>6s} | {'vector steps':>12s} | {'env steps/s':>11s}")
    for model in ("physics", "surrogate"):
        n = max(2, vector_steps // 10) if model == "physics" else vector_steps
        for kind in ("sync", "async"):
            rate = vector_throughput(sc.name, model, kind, n, t_end)
            print(f"{model:>10s} | {kind:>6s} | {n:12d} | {rate:11.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="physics_short")
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--burst", type=int, default=50)
    ap.add_argument("--vector-steps", type=int, default=200)
    ap.add_argument("--skip-loop", action="store_true",
                    help="only the surrogate and vector sections")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    if args.skip_loop:
        print_tiers(sc, args.burst, args.t_end, args.vector_steps)
        return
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
    print_tiers(sc, args.burst, args.t_end, args.vector_steps)


if __name__ == "__main__":
    main()
