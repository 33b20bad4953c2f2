"""Random worlds on the physics: does the kinematic ranking of the laws carry over (issue 23)?

The worlds of ``benchmarks/random_worlds.py`` (``controllers.random_scenarios``, seeded), run
on the MuJoCo closed loop (as-built robot, true poses, the calibrated u_max, the loop's ``a``
and hysteresis: ``stickslip navigate --model physics``), both laws in one batch, with the
defaults and, with ``--settings defaults,paper``, the paper's (``defaults = "paper"``; a k = 4
the check refuses is reported as refused and not run). Each run stops once the true distance is
under 100 um (``[physics] stop_distance``) or at ``--t-end``. Prints one line per world and law:
arrived, time to 100 um, time to half the start's distance (a horizon that fits where arrival
does not), closest clearance, contact; with the kinematic run of the same world (its own
u_max, Section IV error, 30 s) beside it.

    .venv/bin/python benchmarks/physics_sample.py [--seeds 0,1,2] [--t-end 10]
        [--settings defaults]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

from controllers import CONTROLLERS, ScenarioError, simulate  # noqa: E402
from controllers.random_scenarios import ONE_ROBOT, random_scenario  # noqa: E402
from stickslip_mj.closed_loop.episodes import run_physics  # noqa: E402
from stickslip_mj.closed_loop.scenario import scenario_from_dict  # noqa: E402
from stickslip_mj.core.errors import UserError  # noqa: E402

REACH = 1e-4
"""m, arrival: the true distance under 100 um (the kinematic benchmark's criterion)."""


def _scenario(seed: int, settings: str, t_end: float):
    data = random_scenario(seed, ONE_ROBOT)
    if settings == "paper":
        data["navigation"] = {"defaults": "paper"}
    data["physics"] = {"t_end": t_end, "stop_distance": REACH}
    return scenario_from_dict(data, name=f"world{seed}")


def _half(t, distance) -> str:
    """The first instant (s) at which the distance is half the start's, or "-"."""
    hit = t[distance <= 0.5 * distance[0]]
    return f"{hit[0]:.2f}" if len(hit) else "-"


def main() -> None:
    """Run the sample and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated world seeds")
    ap.add_argument("--t-end", type=float, default=10.0, help="physics horizon, s")
    ap.add_argument("--settings", default="defaults", help="defaults and/or paper")
    args = ap.parse_args()
    print("| world | settings | law | k | start distance (mm) | physics: arrived, t (s) "
          f"| left at {args.t_end:g} s (mm) | t to half (s) | clearance (mm) | contact "
          f"| kinematic: arrived, t (s) | left at {args.t_end:g} s (mm) | t to half (s) "
          "| clearance (mm) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in (int(s) for s in args.seeds.split(",")):
        for settings in args.settings.split(","):
            scen = _scenario(seed, settings, args.t_end)
            try:
                nav, verdict = scen.checked_navigation()
            except ScenarioError:
                print(f"| {seed} | {settings} | both | {scen.navigation.k} | refused by the check "
                      f"| | | | | |", flush=True)
                continue
            kin = {law: simulate(scen.world, nav, scen.make_controller(law, nav),
                                 scen.error_model(), q0=scen.start, dt=scen.controller.dt,
                                 t_end=scen.simulation.t_end, seed=0, stop_distance=REACH)
                   for law in CONTROLLERS}
            t0 = time.perf_counter()
            try:
                results = run_physics(scen, CONTROLLERS, nthread=1)
            except UserError as exc:
                print(f"| {seed} | {settings} | both | {verdict.k:g} | {exc} | | | | | |")
                continue
            wall = time.perf_counter() - t0
            for law, r in zip(CONTROLLERS, results, strict=True):
                t100 = r.t[r.distance < REACH]
                phys = f"yes, {t100[0]:.2f}" if len(t100) else \
                    f"no ({1e3 * r.final_distance_m:.1f} mm left)"
                k = kin[law]
                kt = "no" if k.time_to_100um_s is None else f"yes, {k.time_to_100um_s:.2f}"
                at = k.distance[min(len(k.t) - 1, int(round(args.t_end / scen.controller.dt)))]
                print(f"| {seed} | {settings} | {law} | {verdict.k:g} | "
                      f"{1e3 * float(r.distance[0]):.1f} | {phys} | "
                      f"{1e3 * r.final_distance_m:.2f} | {_half(r.t, r.distance)} | "
                      f"{1e3 * float(r.clearance.min()):.2f} | {'yes' if r.collided else 'no'} | "
                      f"{kt} | {1e3 * float(at):.2f} | {_half(k.t, k.distance)} | "
                      f"{1e3 * k.min_clearance_m:.2f} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
