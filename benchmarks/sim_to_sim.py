"""The sim-to-sim gap: a favoured law tuned on the surrogate tier, evaluated on the physics.

1. **Search** (surrogate only): the favoured law's saturation constant ``a`` (a multiple of the
   physics set-up's, episodes.make_controllers) and its hysteresis ``h`` over a grid, each
   pair run from ``--train`` seeded starts; the pair that reaches 100 um from the most starts,
   then in the least mean time, is chosen.
2. **Evaluation**: the set-up law and the tuned one from ``--test`` other starts on both tiers
   (the same starts): return (the progress in mm, less the penalties) and time to 100 um.
3. **One-period agreement**: at every period of the physics episodes (and of a random policy's
   episode, for mixed requests) the surrogate's prediction from the same pose and request
   against what the physics did, split by what the period was: 0-1, 2-4 or 5-9 periods after a
   change of axis, steady motion (10 periods or more on one axis) above or below the mode switch
   (stepping or scanning), and a random policy's periods (a new mixed request each); and over
   windows of ``--window`` steady periods (the surrogate stepped open loop with the physics'
   requests from the window's first pose).

Starts are drawn uniformly from an annulus of ``--near``-``--far`` m about the goal in the free set
(the bumper's margin kept), headings within +-0.5 rad, from ``--seed``.

    python benchmarks/sim_to_sim.py [--scenario physics_short] [--t-end 2.0] [--train 16]
        [--test 4]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import time

import gymnasium
import numpy as np

from controllers import REACH_DISTANCE
from controllers.se2 import se2_step_one
from stickslip_mj.apps.env import ENV_ID, ControllerPolicy
from stickslip_mj.closed_loop.scenario import load_scenario

A_FACTORS = (0.125, 0.25, 0.5, 1.0, 2.0)
HYSTERESES = (1.0, 1.5, 3.0)


def starts(sc, n: int, seed: int, near: float, far: float, margin: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    goal = np.asarray(sc.goal, float)
    out = []
    while len(out) < n:
        r, ang = rng.uniform(near, far), rng.uniform(-math.pi, math.pi)
        xy = goal[:2] + r * np.array([math.cos(ang), math.sin(ang)])
        if sc.world.clearance(xy) > margin:
            out.append([xy[0], xy[1], goal[2] + rng.uniform(-0.5, 0.5)])
    return np.array(out)


def episode(env, policy, start, periods: list | None = None) -> dict:
    """One episode; with ``periods`` a list, (pose, u, direction, next pose) per period."""
    obs, info = env.reset(options={"start": start})
    if policy is not None:
        policy.reset()
    total, done, reached = 0.0, False, None
    while not done:
        pose, previous = info["pose"], getattr(policy, "previous", -1)
        action = policy(obs) if policy is not None else env.action_space.sample()
        obs, reward, term, trunc, info = env.step(action)
        total += reward
        done = term or trunc
        if periods is not None:
            j = getattr(policy, "previous", -1)
            periods.append((pose, info["u"], j, previous, info["pose"]))
        if reached is None and info["distance"] <= REACH_DISTANCE:
            reached = info["t"]
    return dict(ret=total, reached=reached, collided=bool(info["collided"]), t=info["t"])


def search(env, sc, train: np.ndarray, base_a: float) -> tuple[dict, list]:
    rows = []
    for fa, h in itertools.product(A_FACTORS, HYSTERESES):
        params = {"a": base_a * fa, "hysteresis": h}
        pol = ControllerPolicy(env, params=params)
        eps = [episode(env, pol, q) for q in train]
        times = [e["reached"] for e in eps if e["reached"] is not None]
        rows.append(dict(a_factor=fa, hysteresis=h, params=params, reached=len(times),
                         mean_time=statistics.mean(times) if times else math.inf,
                         ret=statistics.mean(e["ret"] for e in eps)))
    best = min(rows, key=lambda r: (-r["reached"], r["mean_time"]))
    return best, rows


BUCKETS = ((0, 1), (2, 4), (5, 9))
"""Periods since the last change of axis (0: the period of the change) told apart."""
STEADY = 10
"""Periods after a change of axis from which a period counts as steady."""


def labels_of(ep: list, mode_switch: np.ndarray) -> list[str]:
    """What each period of an episode was: held, mixed, how long after an axis change, steady."""
    out, since = [], 0
    for k, (_, u, j, previous, _) in enumerate(ep):
        since = 0 if (k == 0 or j != previous) else since + 1
        if not np.any(u):
            out.append("held")
        elif np.count_nonzero(u) > 1:
            out.append("random policy: a new mixed request each")
        elif since >= STEADY:
            mode = "stepping" if np.max(np.abs(u) / mode_switch) >= 1 else "scanning"
            out.append(f"steady ({STEADY}+ periods on the axis), {mode}")
        else:
            lo, hi = next(bk for bk in BUCKETS if bk[0] <= since <= bk[1])
            out.append(f"{lo}-{hi} periods after an axis change")
    return out


def agreement(sur, episodes: list, mode_switch: np.ndarray, T: float, window: int) -> dict:
    """RMS and worst |predicted - performed| position, um, by kind of period or window."""
    kinds: dict[str, list] = {}
    for ep in episodes:
        labels = labels_of(ep, mode_switch)
        steady = f"steady ({STEADY}+ periods on the axis), stepping"
        for k, (pose, u, _, _, after) in enumerate(ep):
            if labels[k] == "held":
                continue
            x, y, _ = se2_step_one(*pose.tolist(), *sur.loop.velocity(u).tolist(), T)
            kinds.setdefault(labels[k], []).append(
                (math.hypot(x - after[0], y - after[1]), math.hypot(*(after[:2] - pose[:2]))))
        for k in range(0, len(ep) - window + 1, window):  # windows that do not overlap
            if any(lab != steady for lab in labels[k:k + window]) or \
                    len({ep[m][2] for m in range(k, k + window)}) > 1:
                continue
            q = ep[k][0].tolist()
            for m in range(k, k + window):
                q = list(se2_step_one(*q, *sur.loop.velocity(ep[m][1]).tolist(), T))
            end, start = ep[k + window - 1][4], ep[k][0]
            kinds.setdefault(f"{window} steady stepping periods, open loop", []).append(
                (math.hypot(q[0] - end[0], q[1] - end[1]), math.hypot(*(end[:2] - start[:2]))))
    out = {}
    for kind, vals in sorted(kinds.items()):
        e = np.array(vals)
        out[kind] = dict(periods=len(e), rms_um=float(np.sqrt(np.mean(e[:, 0] ** 2)) * 1e6),
                         worst_um=float(e[:, 0].max() * 1e6),
                         share=float(np.sqrt(np.mean(e[:, 0] ** 2)) /
                                     max(np.sqrt(np.mean(e[:, 1] ** 2)), 1e-30)))
    return out


def fmt(t: float | None) -> str:
    return "-" if t is None else f"{t:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="physics_short")
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--train", type=int, default=16)
    ap.add_argument("--test", type=int, default=4)
    ap.add_argument("--near", type=float, default=0.004)
    ap.add_argument("--far", type=float, default=0.012)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--window", type=int, default=10)
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    kw = dict(scenario=sc, t_end=args.t_end)
    sur = gymnasium.make(ENV_ID, model="surrogate", **kw).unwrapped
    margin = max(0.0, sur.parts.built.preset.robot.platform_radius - sc.world.robot_radius)
    train = starts(sc, args.train, args.seed, args.near, args.far, margin)
    test = starts(sc, args.test, args.seed + 1, args.near, args.far, margin)
    base = ControllerPolicy(sur)
    base_params = {"a": base.controller.a, "hysteresis": base.controller.hysteresis}
    t0 = time.perf_counter()
    best, rows = search(sur, sc, train, base_params["a"])
    t_search = time.perf_counter() - t0
    print(f"{sc.name}: search on the surrogate, {len(rows)} pairs x {len(train)} starts "
          f"({args.near * 1e3:g}-{args.far * 1e3:g} mm from the goal), t_end {args.t_end:g} s, "
          f"{t_search:.1f} s wall")
    print(f"{'a / a_setup':>11s} | {'h':>4s} | {'reached':>7s} | {'mean time s':>11s} | "
          f"{'mean return':>11s}")
    for r in rows:
        print(f"{r['a_factor']:11g} | {r['hysteresis']:4g} | {r['reached']:3d}/{len(train):<3d} | "
              f"{r['mean_time']:11.3f} | {r['ret']:11.3f}")
    print(f"set-up law a = {base_params['a']:.4g} /m, h = {base_params['hysteresis']:g}; tuned "
          f"a = {best['params']['a']:.4g} /m, h = {best['params']['hysteresis']:g}")
    phy = gymnasium.make(ENV_ID, model="physics", nthread=1, **kw).unwrapped
    table, episodes = [], []
    for name, params in (("set-up", base_params), ("tuned", best["params"])):
        for tier, env in (("surrogate", sur), ("physics", phy)):
            pol = ControllerPolicy(env, params=params)
            t0 = time.perf_counter()
            for i, q in enumerate(test):
                episodes.append([])
                e = episode(env, pol, q, episodes[-1] if tier == "physics" else None)
                table.append(dict(law=name, tier=tier, start=i, **e))
            print(f"  {name} on {tier}: {time.perf_counter() - t0:.1f} s wall", flush=True)
    episodes = [ep for ep in episodes if ep]
    episodes.append([])
    phy.action_space.seed(args.seed)
    episode(phy, None, test[0], episodes[-1])
    print(f"\nevaluation from {len(test)} other starts (return: progress in mm less penalties; "
          f"time to 100 um, s, '-' not reached by t_end)")
    print(f"{'law':>7s} | {'start':>5s} | {'surrogate return':>16s} | {'physics return':>14s} | "
          f"{'surrogate time':>14s} | {'physics time':>12s}")
    for name in ("set-up", "tuned"):
        for i in range(len(test)):
            s, p = (next(r for r in table if r["law"] == name and r["tier"] == tier
                         and r["start"] == i) for tier in ("surrogate", "physics"))
            print(f"{name:>7s} | {i:5d} | {s['ret']:16.3f} | {p['ret']:14.3f} | "
                  f"{fmt(s['reached']):>14s} | {fmt(p['reached']):>12s}")
    for name in ("set-up", "tuned"):
        line = []
        for tier in ("surrogate", "physics"):
            rows_t = [r for r in table if r["law"] == name and r["tier"] == tier]
            times = [r["reached"] for r in rows_t if r["reached"] is not None]
            line.append(f"{tier} {statistics.mean(r['ret'] for r in rows_t):.3f} mm, "
                        f"{statistics.mean(times) if times else math.nan:.3f} s "
                        f"({len(times)}/{len(rows_t)} reached)")
        print(f"{name:>7s} mean return, time to 100 um: " + "; ".join(line))
    T = sur.control_period
    agree = agreement(sur, episodes, sur.parts.inverse.mode_switch, T, args.window)
    print("\none-period agreement on the physics episodes above (and one random-policy episode):"
          "\nthe surrogate's step from the physics' pose and request against the physics' step")
    print(f"{'period':>45s} | {'count':>5s} | {'RMS error um':>12s} | {'worst um':>8s} | "
          f"{'RMS err / RMS motion':>20s}")
    for kind, a in agree.items():
        print(f"{kind:>45s} | {a['periods']:5d} | {a['rms_um']:12.2f} | {a['worst_um']:8.2f} | "
              f"{a['share']:20.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(search=rows, best=best, evaluation=table, agreement=agree), f,
                      indent=1, default=float)


if __name__ == "__main__":
    main()
