"""Law (5) with the six axes against the 26 cube directions on paper_sim (kinematic model).

Prints a table: time to 100 um, final distance and collisions for each set, without error and
with the paper's Section IV error (scenario [error], several seeds). Usage:

    .venv/bin/python benchmarks/directions.py [--seeds 5] [--scenario scenarios/paper_sim.toml]

Speeds along the 26 directions (scaled space v = (u_x, u_y, L_theta u_theta), box
``|v_i| <= V_i = (u_x^max, u_y^max, L_theta u_theta^max)``):

* ``box``: the largest speed along d inside the box, ``min_i V_i / |d_i|`` (a corner diagonal
  may go sqrt 3 times faster than the slowest axis: all channels at their limits at once);
* ``ellipsoid``: the largest inside the inscribed ellipsoid ``sum (v_i / V_i)^2 <= 1``,
  ``1 / |d / V|``; the axes keep their limits and no diagonal exceeds the fastest axis.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from controllers import cube_directions, load_scenario, simulate

ROOT = Path(__file__).resolve().parents[1]


def sets(scen, nav):
    """The direction sets compared: name -> HalfDirections (None: the axes)."""
    box = np.array([*scen.controller.u_max[:2], nav.heading_length * scen.controller.u_max[2]])
    d = cube_directions().vectors
    return {
        "axes (6)": None,
        "cube26, box": cube_directions(),
        "cube26, ellipsoid": cube_directions(1.0 / np.linalg.norm(d / box, axis=1)),
    }


def main() -> None:
    """Run the comparison and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_sim.toml"))
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    scen = load_scenario(args.scenario, extensions=("physics",))
    nav = scen.navigation_function()
    base = scen.make_controller("favoured", nav)
    print(f"{scen.name}: dt {scen.controller.dt} s, t_end {scen.simulation.t_end} s, "
          f"u_max {scen.controller.u_max}, a {scen.controller.a} 1/m, L {nav.heading_length} m")
    print(f"{'set':<20} {'kappa':>6} {'error':>8} {'t100um s (per seed)':<34} "
          f"{'median':>7} {'final m (max)':>13} {'collided':>8}")
    for name, dirs in sets(scen, nav).items():
        ctrl = base if dirs is None else dataclasses.replace(base, directions=dirs)
        for label, err, seeds in (("none", None, [0]),
                                  ("paper", scen.error_model(), range(args.seeds))):
            t0 = time.perf_counter()
            runs = [simulate(scen.world, nav, ctrl, err, q0=scen.start, dt=scen.controller.dt,
                             t_end=scen.simulation.t_end, seed=s) for s in seeds]
            times = [r.time_to_100um_s for r in runs]
            shown = " ".join("-" if t is None else f"{t:.2f}" for t in times)
            reached = [t for t in times if t is not None]
            med = f"{np.median(reached):.2f}" if len(reached) == len(times) else "-"
            print(f"{name:<20} {ctrl.directions.kappa:6.3f} {label:>8} {shown:<34} {med:>7} "
                  f"{max(r.final_distance_m for r in runs):13.2e} "
                  f"{sum(r.collided for r in runs):>8}   ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
