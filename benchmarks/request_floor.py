"""Every k moves (issue 23 item 2): the favoured law's request over free space, per k and shaping.

For random one-robot worlds (:data:`controllers.random_scenarios.ONE_ROBOT`, seeds 0..n-1) and
``paper_sim``, 20,000 uniform free poses (uniform headings) more than 1 mm from the goal, the
request ``max_i |u_i| / u_i^max`` of the favoured law (a = 1/m, rate argmax) at each k of the
ladder. Prints, per shaping and k, the worst world's 0.1 % and 1 % quantiles and the largest
share of poses asking under 1 % of u_max. Usage:

    .venv/bin/python benchmarks/request_floor.py [--worlds 4]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from controllers import load_scenario, scenario_from_dict
from controllers.central import FavouredController
from controllers.random_scenarios import random_scenario
from controllers.shaping import Shaping

ROOT = Path(__file__).resolve().parents[1]
KS = (1, 2, 4, 8, 16, 32, 50)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=4)
    args = ap.parse_args()
    scens = [scenario_from_dict(random_scenario(s)) for s in range(args.worlds)]
    scens.append(load_scenario(ROOT / "scenarios" / "paper_sim.toml",
                               extensions=("physics", "camera", "estimator")))
    rng = np.random.default_rng(0)
    poses = []
    for sc in scens:
        q = np.c_[sc.world.sample_free(rng, 20000), rng.uniform(-np.pi, np.pi, 20000)]
        poses.append(q[np.linalg.norm(q[:, :2] - sc.goal[:2], axis=1) > 1e-3])
    print("| shaping | k | 0.1 % quantile (worst world) | 1 % quantile | poses under 1 % of u_max "
          "(worst world) |")
    print("|---|---|---|---|---|")
    for shaping in Shaping:
        for k in KS:
            q01, q1, low = [], [], []
            for sc, q in zip(scens, poses, strict=True):
                u_max = np.asarray(sc.controller.u_max)
                law = FavouredController(sc.with_k(float(k)), u_max, 1.0, shaping=shaping)
                frac = np.max(np.abs(law.commands(q)[0]) / u_max, axis=1)
                q01.append(np.quantile(frac, 1e-3))
                q1.append(np.quantile(frac, 1e-2))
                low.append(np.mean(frac < 0.01))
            print(f"| {shaping.value} | {k} | {min(q01):.3g} | {min(q1):.3g} | "
                  f"{100 * max(low):.1f}% |")


if __name__ == "__main__":
    main()
