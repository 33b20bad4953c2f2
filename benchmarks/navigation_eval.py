"""Evaluations per second of phi and grad phi: vectorised batches vs a plain Python loop.

Run: ``.venv/bin/python benchmarks/navigation_eval.py [--max-loop N]``. Prints a table; it asserts
nothing about timings.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from stickslip_mj.closed_loop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def rate(fn, n: int, min_time: float = 0.2) -> float:
    """Evaluations per second of ``fn`` (which evaluates n states), repeated for min_time."""
    reps, t0 = 0, time.perf_counter()
    while True:
        fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return reps * n / dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-loop", type=int, default=10_000, help="largest n for the loop")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scen = load_scenario(ROOT / "scenarios" / "paper_sim.toml")
    nav = scen.navigation_function()
    rng = np.random.default_rng(args.seed)
    print(f"paper_sim.toml, k = {nav.k}, {len(scen.world.obstacles)} obstacles; evals/s")
    print(f"{'n':>9} | {'phi vec':>12} | {'grad vec':>12} | {'phi loop':>12} | {'grad loop':>12}")
    print("-" * 70)
    for n in (1, 100, 10_000, 1_000_000):
        q = np.c_[scen.world.sample_free(rng, n), rng.uniform(-np.pi, np.pi, n)]
        pv = rate(lambda q=q: nav.value(q), n)
        gv = rate(lambda q=q: nav.gradient(q), n)
        if n <= args.max_loop:
            rows = list(q)
            pl = rate(lambda rows=rows: [nav.value(r) for r in rows], n)
            gl = rate(lambda rows=rows: [nav.gradient(r) for r in rows], n)
            loop = f"{pl:12.3g} | {gl:12.3g}"
        else:
            loop = f"{'(skipped)':>12} | {'(skipped)':>12}"
        print(f"{n:>9} | {pv:12.3g} | {gv:12.3g} | {loop}")


if __name__ == "__main__":
    main()
