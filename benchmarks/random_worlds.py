"""Navigation without tuning (issue 23): random worlds with the defaults, on the kinematic model.

Worlds come from :func:`controllers.random_scenarios.random_scenario` (seeded; ``ONE_ROBOT``:
1-5 obstacles of 3-8 mm, a 14 mm robot in an 80 mm workspace; ``TEAM``: three 14 mm robots,
two 4-6 mm obstacles), written as a new user writes them: no ``[navigation]`` or
``[controller]`` table. Each runs both laws with the defaults (k = "auto", picked by the check
before the run; ``-log(1 - phi)`` shaping; Section IV error, seed 0; 30 s), and with the paper's
settings (``[navigation] defaults = "paper"``: k = 4, the law on phi itself): there the check
refuses most worlds; they are also run anyway (the check bypassed) to show what a user got.
Prints arrival within 100 um, time to 100 um, clearance and collisions per settings and law.
Every run stops at arrival (all robots within 100 um) or at 30 s; the clearance is the
smallest up to there.

    .venv/bin/python benchmarks/random_worlds.py [--one 200] [--team 50] [--jobs 1]
        [--from-one 0] [--from-team 0] [--settings defaults,paper,transformation]
        [--tables-from LOG [LOG ...]]
"""

from __future__ import annotations

import os

# One BLAS thread: the checks' L-BFGS polish spends 1.2 ms per 2-variable step in a threaded
# OpenBLAS on a loaded machine, against 0.15 ms in one thread (measured here, 7x).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import ast  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
from multiprocessing import Pool  # noqa: E402

import numpy as np  # noqa: E402

from controllers import (  # noqa: E402
    AUTO,
    CONTROLLERS,
    K_LADDER,
    ScenarioError,
    scenario_from_dict,
    simulate,
    simulate_multi,
)
from controllers.kinematic import REACH_DISTANCE  # noqa: E402
from controllers.random_scenarios import ONE_ROBOT, TEAM, random_scenario  # noqa: E402

SETTINGS = ("defaults", "paper", "transformation", "transformation-unbounded")
"""The defaults; the paper's (``defaults = "paper"``); ``kind = "transformation"`` (one robot),
with its step bound (controllers/step_bound.py) and without it (for comparison only)."""


def _scenario(seed: int, team: bool, settings: str):
    data = random_scenario(seed, TEAM if team else ONE_ROBOT)
    if settings == "paper":
        data["navigation"] = {"defaults": "paper"}
    elif settings.startswith("transformation"):
        data["navigation"] = {"kind": "transformation"}
    return scenario_from_dict(data, name=str(seed))


def _run(scen, nav, law: str, team: bool, bounded: bool = True) -> dict:
    c = scen.controller
    if team:
        r = simulate_multi(nav, scen.make_controller(law, nav), scen.error_model(),
                           q0=scen.starts, dt=c.dt, t_end=scen.simulation.t_end, seed=0)
        times = r.time_to_100um_s
        t100 = None if any(t is None for t in times) else max(times)
        return {"t100": t100, "clearance": float(min(r.min_clearance_m)),
                "collided": bool(r.any_collided)}
    ctrl = scen.make_controller(law, nav)
    if not bounded:
        ctrl = dataclasses.replace(ctrl, step_bound=None)
    r = simulate(scen.world, nav, ctrl, scen.error_model(), q0=scen.start, dt=c.dt,
                 t_end=scen.simulation.t_end, seed=0, stop_distance=REACH_DISTANCE)
    return {"t100": r.time_to_100um_s, "clearance": r.min_clearance_m, "collided": r.collided}


def world(args: tuple[int, bool, tuple[str, ...]]) -> list[dict]:
    """Every (settings, law) row of one world, for the settings asked."""
    seed, team, which = args
    rows = []
    for settings in which:
        if team and settings.startswith("transformation"):
            continue  # one robot only (refused at load for a team)
        scen = _scenario(seed, team, settings)
        t0 = time.perf_counter()
        try:
            nav, verdict = scen.checked_navigation()
            refused, k = False, verdict.k
        except ScenarioError:  # a given k fails, or no k of the ladder passes ("auto")
            k = scen.navigation.k if scen.navigation.k != AUTO else float(K_LADDER[-1])
            nav, refused = scen.with_k(float(k)), True
        check_s = time.perf_counter() - t0
        for law in CONTROLLERS:
            rows.append({"seed": seed, "team": team, "settings": settings, "law": law,
                         "refused": refused, "k": None if k is None else float(k),
                         "check_s": check_s,
                         **_run(scen, nav, law, team,
                                bounded=settings != "transformation-unbounded")})
    return rows


def _table(rows: list[dict], team: bool) -> None:
    print(f"\n{'three-robot' if team else 'one-robot'} worlds "
          f"({len({r['seed'] for r in rows})}):")
    print("| settings | law | k (median, max) | check s (median, max) | refused by the check "
          "| arrive in 30 s | t to 100 um, s (median, max) | min clearance, mm | collisions |")
    print("|---|---|---|---|---|---|---|---|---|")
    for settings in SETTINGS:
        for law in CONTROLLERS:
            sel = [r for r in rows if r["settings"] == settings and r["law"] == law]
            if not sel:
                continue
            ks = np.array([np.nan if r["k"] is None else float(r["k"]) for r in sel])
            cs = np.array([r["check_s"] for r in sel])
            ts = np.array([r["t100"] for r in sel if r["t100"] is not None])
            arrived = len(ts)
            t_txt = f"{np.median(ts):.1f}, {ts.max():.1f}" if arrived else "-"
            k_txt = "-" if np.isnan(ks).all() else f"{np.median(ks):g}, {ks.max():g}"
            print(f"| {settings} | {law} | {k_txt} | "
                  f"{np.median(cs):.2f}, {cs.max():.2f} | "
                  f"{sum(r['refused'] for r in sel)} | {arrived}/{len(sel)} "
                  f"({100 * arrived / len(sel):.1f}%) | {t_txt} | "
                  f"{1e3 * min(r['clearance'] for r in sel):.2f} | "
                  f"{sum(r['collided'] for r in sel)} |")


def main() -> None:
    """Run the worlds and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--one", type=int, default=200, help="one-robot worlds (seeds 0..n-1)")
    ap.add_argument("--team", type=int, default=50, help="three-robot worlds (seeds 0..n-1)")
    ap.add_argument("--from-one", type=int, default=0,
                    help="first one-robot seed (resume a cut-short run: seeds from..one-1)")
    ap.add_argument("--from-team", type=int, default=0, help="first team seed, likewise")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--settings", default=",".join(SETTINGS),
                    help=f"comma-separated subset of {', '.join(SETTINGS)}")
    ap.add_argument("--tables-from", metavar="LOG", nargs="+",
                    help="print the tables of the 'row' lines of earlier runs' outputs "
                         "(cut-short and resumed ones included) and exit")
    args = ap.parse_args()
    if args.tables_from:
        rows = []
        for log in args.tables_from:
            with open(log, encoding="utf-8") as f:
                rows += [ast.literal_eval(line[4:]) for line in f if line.startswith("row {")]
        _tables(rows)
        return
    which = tuple(s for s in args.settings.split(",") if s)
    if not set(which) <= set(SETTINGS):
        raise SystemExit(f"--settings: one or more of {', '.join(SETTINGS)}, got {args.settings}")
    tasks = [(s, False, which) for s in range(args.from_one, args.one)] + \
        [(s, True, which) for s in range(args.from_team, args.team)]
    t0 = time.perf_counter()
    rows = []
    with Pool(args.jobs) as pool:
        for rs in pool.imap(world, tasks):
            rows += rs
            for r in rs:  # one line per run as it ends, so that a cut-short run still tells
                print("row", r, flush=True)
    _tables(rows)
    print(f"\n{time.perf_counter() - t0:.0f} s with {args.jobs} worker(s)")


def _tables(rows: list[dict]) -> None:
    for team in (False, True):
        sel = [r for r in rows if r["team"] == team]
        if sel:
            _table(sel, team)
    print("(refused with \"auto\": no k up to 50 passes; run anyway with k = 50)")
    fails = [(r["seed"], r["team"], r["law"]) for r in rows
             if r["settings"] == "defaults" and r["t100"] is None]
    print(f"defaults that did not arrive (seed, team, law): {fails}")


if __name__ == "__main__":
    main()
