"""Cost of the one-robot k check (controllers.navigation.check_k) at 10, 100 and 1000 obstacles.

Worlds from :func:`controllers.world.random_world` (seeded): an 80 mm workspace, a 0.5 mm
robot, obstacles of 2-4 mm (10), 0.8-1.5 mm (100) and 0.2-0.4 mm (1000), gaps >= 0.2 mm, a
random free goal. Per world: the grid (``plane_grid``, once per world, shared by every k) and
one k (``check_k`` on that grid: the candidates' descents), with the candidate count and the
grid spacing against the smallest gap. One BLAS thread, one process.

    .venv/bin/python benchmarks/check_cost.py [--obstacles 10,100,1000] [--k 4] [--seed 0]
        [--sample N]   # time N of the candidates' descents and scale (for 1000 obstacles)
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from controllers import NavigationFunction  # noqa: E402
from controllers.grid_check import (  # noqa: E402
    check_k,
    descend_ratio,
    grid_candidates,
    plane_grid,
)
from controllers.world import random_world  # noqa: E402

SIZES = {10: (0.002, 0.004), 100: (0.0008, 0.0015), 1000: (0.0002, 0.0004)}
"""Obstacle radius range (m) per obstacle count: each world fills a similar share of the disc."""
GAP = 2e-4
"""Smallest free gap (m) between inflated obstacles and the shrunk boundary."""


def main() -> None:
    """Time the grid and one k per world and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--obstacles", default="10,100,1000", help="comma-separated counts")
    ap.add_argument("--k", type=float, default=4.0, help="the k checked")
    ap.add_argument("--seed", type=int, default=0, help="seed of the worlds")
    ap.add_argument("--sample", type=int, default=0,
                    help="time only this many candidates' descents (every 1/n-th) and scale "
                         "to all of them (0: the whole check_k)")
    args = ap.parse_args()
    print("| obstacles m | grid (once) | one k (descents) | candidates | spurious | "
          "grid spacing vs smallest gap |")
    print("|---|---|---|---|---|---|")
    for m in (int(s) for s in args.obstacles.split(",")):
        world = random_world(np.random.default_rng(args.seed), n_obstacles=m,
                             workspace_radius=0.08, robot_radius=0.0005,
                             obstacle_radius=SIZES.get(m, SIZES[100]), min_gap=GAP)
        goal = world.sample_free(np.random.default_rng(args.seed + 1), 1)[0]
        nav = NavigationFunction(world, np.array([*goal, 0.0]), args.k)
        t0 = time.perf_counter()
        grid = plane_grid(nav)
        t1 = time.perf_counter()
        if args.sample:
            cand = grid_candidates(nav, grid)
            picked = cand[:: max(1, len(cand) // args.sample)][: args.sample]
            ends = [descend_ratio(nav, np.array([grid.xs[i], grid.ys[j]]))[1]
                    for i, j in picked]
            per = (time.perf_counter() - t1) / max(1, len(picked))
            print(f"| {m} | {t1 - t0:.2f} s | {per * len(cand):.0f} s (est.: {len(picked)} "
                  f"descents timed, {per:.2f} s each) | {len(cand)} | "
                  f"{ends.count('minimum')} of the {len(picked)} | "
                  f"{1e3 * grid.spacing_m:.2f} mm vs {1e3 * GAP:.1f} mm |", flush=True)
            continue
        result = check_k(nav, grid=grid)
        t2 = time.perf_counter()
        print(f"| {m} | {t1 - t0:.2f} s | {t2 - t1:.2f} s | {result.n_candidates} | "
              f"{len(result.spurious_minima)} | {1e3 * grid.spacing_m:.2f} mm vs "
              f"{1e3 * GAP:.1f} mm |", flush=True)


if __name__ == "__main__":
    main()
