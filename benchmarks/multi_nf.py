"""Cost of the multi-robot navigation function against N, and the three-robot swap, kinematic.

Table 1: microseconds per value+gradient call for one configuration (what the central law pays
per control instant) and per configuration in a batch of 1024, for N robots of radius 8 mm with
three obstacles in a 100 mm disc; F is the number of beta factors (N (1 + M) + N (N - 1) / 2).
Beside it, the relation counts of the two relation-verification forms this package does not
use: Loizou-Kyriakopoulos 2002 (every non-empty set of the P robot pairs is a relation) and
johnyf/nfsim's decentralised makrnf (per robot, every non-empty set of the other N - 1 robots,
each relation verification multiplying the other relations of its level).

Table 2 (``--swap``): three 12 mm robots exchange places through the middle of a 60 mm disc
(the exactly mirror-symmetric layout of tests/controllers/test_multi.py), kinematic, 60 s, under the
favoured law (hysteresis 1 and 1.5) and the whole-space baseline, descending phi or
-log(1 - phi), without error and with the Section IV error (floor 0.01, five seeds).
Prints tables; asserts nothing.

    python benchmarks/multi_nf.py [--max-n 8] [--swap]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from controllers import (
    Disc,
    FavouredController,
    MultiRobotWorld,
    PaperError,
    TeamNavigationFunction,
    WholeSpaceController,
    check_k_multi,
    simulate_multi,
)

OBSTACLES = (Disc((0.0, 0.03), 0.006), Disc((-0.026, -0.015), 0.005), Disc((0.026, -0.015), 0.004))


def per_call(f, repeat: int) -> float:
    """Best of 3 mean wall times (s) of ``repeat`` calls of ``f``."""
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(repeat):
            f()
        best = min(best, (time.perf_counter() - t) / repeat)
    return best


def cost_table(max_n: int) -> None:
    print("N   F    us/call (m=1)  us/config (m=1024)  check_k_multi 64 (s)"
          "  LK02 relations  nfsim relations/robot  nfsim RVF products")
    rng = np.random.default_rng(0)
    for n in range(1, max_n + 1):
        world = MultiRobotWorld(Disc((0.0, 0.0), 0.1), OBSTACLES, (0.008,) * n)
        pos = world.sample_free(rng, 1025, margin=1e-3)
        q = np.concatenate([pos, rng.uniform(-np.pi, np.pi, (1025, n, 1))], axis=2)
        nav = TeamNavigationFunction(world, q[0], 4.0)
        one = q[1:2]
        batch = q[1:]
        t1 = per_call(lambda: nav.value_and_gradient(one), 200)  # noqa: B023
        tb = per_call(lambda: nav.value_and_gradient(batch), 3) / len(batch)  # noqa: B023
        t = time.perf_counter()
        check_k_multi(nav, samples=64)
        tk = time.perf_counter() - t
        p = n * (n - 1) // 2
        factors = n * (1 + len(OBSTACLES)) + p
        lk = 2**p - 1
        nf = 2 ** (n - 1) - 1
        products = sum(math.comb(n - 1, lv) ** 2 for lv in range(1, n))
        print(f"{n:<3d} {factors:<4d} {t1 * 1e6:13.1f}  {tb * 1e6:18.2f}  {tk:20.2f}"
              f"  {lk:14d}  {nf:21d}  {products:18d}")


def swap_table() -> None:
    world = MultiRobotWorld(Disc((0.0, 0.0), 0.06), (), (0.012,) * 3)
    c = 0.04 * math.cos(math.radians(30))
    start = np.array([[0.0, 0.04, 0.0], [-c, -0.02, 0.0], [c, -0.02, 0.0]])
    goal = start * np.array([-1.0, -1.0, 1.0])
    nav = TeamNavigationFunction(world, goal, 3.0)  # choose_k_multi: k = 2 fails, 3 passes
    u_max = np.array([0.01, 0.01, 0.5])
    print("\nswap3, 60 s, dt 0.01 s, k 3, a 1/m; arrival = all robots within 100 um")
    print("law          h    shaping error   arrival (s)          min pair gap (mm)"
          "  axis switches per step  final distance (mm)")
    laws = [("favoured", 1.0), ("favoured", 1.5), ("whole-space", 1.0)]
    for name, h in laws:
        for shaping in ("none", "log"):
            if name == "favoured":
                ctrl = FavouredController(nav, u_max, 1.0, shaping=shaping, hysteresis=h)
            else:
                ctrl = WholeSpaceController(nav, u_max, 1.0, shaping=shaping)
            for label, err, seeds in (("none", None, (0,)),
                                      ("paper", PaperError(u_max, floor=0.01), range(5))):
                arrive, gaps, switch, final = [], [], [], []
                for seed in seeds:
                    res = simulate_multi(nav, ctrl, err, q0=start, t_end=60.0, seed=seed)
                    times = res.time_to_100um_s
                    arrive.append(max(times) if all(x is not None for x in times) else math.nan)
                    gaps.append(res.min_pairwise_clearance_m * 1e3)
                    switch.append(np.mean(np.diff(res.direction, axis=0) != 0))
                    final.append(res.final_distance_m.max() * 1e3)
                span = (f"{np.nanmin(arrive):.1f}-{np.nanmax(arrive):.1f}"
                        if not np.all(np.isnan(arrive)) else "never")
                missed = int(np.sum(np.isnan(arrive)))
                span += f" ({missed} never)" if missed and missed < len(arrive) else ""
                print(f"{name:<12s} {h:<4.1f} {shaping:<7s} {label:<7s} {span:<20s}"
                      f" {min(gaps):17.1f}  {np.mean(switch):22.2f}  {max(final):19.3f}")


def main() -> None:
    """Print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-n", type=int, default=8)
    parser.add_argument("--swap", action="store_true", help="also run the three-robot swap")
    args = parser.parse_args()
    cost_table(args.max_n)
    if args.swap:
        swap_table()


if __name__ == "__main__":
    main()
