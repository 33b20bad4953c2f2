"""The largest k (issue 26 item 1): kinematic runs of short.toml and swap3 at k up to 1e300.

For each k and shaping: the grid check's verdict, the favoured law's request at the start
(fraction of u_max), and a 10 s (one robot) or 20 s (swap3) kinematic run with the Section IV
error model (seed 0): collided, final distance. Prints the bound
:func:`controllers.navcheck.k_max` gives each scenario beside it. About 5 min on 2 cores::

    .venv/bin/python benchmarks/k_bound.py [--ks 4,16,50,128,256,512,1000,1e6]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from controllers import load_scenario, simulate, simulate_multi
from controllers.grid_check import check_k, plane_grid
from controllers.navcheck import start_requests
from controllers.scenario import k_bound
from controllers.team_check import check_k_multi

ROOT = Path(__file__).resolve().parents[1] / "scenarios"


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ks", default="4,16,50,128,256,512,1000,1e6")
    ap.add_argument("--team-ks", default="3,100,200,300,500,1e300")
    args = ap.parse_args()
    sc = load_scenario(ROOT / "short.toml")
    print(f"short.toml: bound {k_bound(sc):.4g}")
    print("| scenario | shaping | k | check | start request | collided | final distance (m) |")
    print("|---|---|---|---|---|---|---|")
    for shaping in ("none", "log"):
        s2 = dataclasses.replace(
            sc, controller=dataclasses.replace(sc.controller, shaping=shaping),
            simulation=dataclasses.replace(sc.simulation, t_end=10.0))
        for k in (float(x) for x in args.ks.split(",")):
            nav = s2.with_k(k)
            ok = check_k(nav, grid=plane_grid(nav)).ok
            fr = start_requests({"f": lambda nav=nav, s2=s2: s2.make_controller("favoured", nav)},
                                s2.start, np.asarray(s2.controller.u_max))["f"][0]
            r = simulate(s2.world, nav, s2.make_controller("favoured", nav), s2.error_model(),
                         q0=s2.start, dt=s2.controller.dt, t_end=10.0, seed=0)
            print(f"| short | {shaping} | {k:g} | {ok} | {fr:.3g} | {r.collided} | "
                  f"{r.final_distance_m:.3g} |", flush=True)
    team = load_scenario(ROOT / "swap3.toml")
    print(f"\nswap3.toml: bound {k_bound(team):.4g}")
    print("| scenario | k | check (start converged) | collided | largest final distance (m) |")
    print("|---|---|---|---|---|")
    for k in (float(x) for x in args.team_ks.split(",")):
        nav = team.with_k(k)
        c = check_k_multi(nav, starts=team.starts[None])
        r = simulate_multi(nav, team.make_controller("favoured", nav), team.error_model(),
                           q0=team.starts, dt=team.controller.dt, t_end=20.0, seed=0)
        far = max(x["final_distance_m"] for x in r.summary()["robots"])
        print(f"| swap3 | {k:g} | {c.ok and bool(c.starts_converged[0])} | {r.any_collided} | "
              f"{far:.3g} |", flush=True)


if __name__ == "__main__":
    main()
