"""Issue 10's fair comparison of the laws on the physics, each law with the same saturation.

For each world (``paper_sim``, ``crossing``) and each saturation shape (``rational``: eq. (5)'s
x / (a + x) for both laws; ``clip``: the hard clip for both), on the as-built robot with true
pose feedback, 14 s:

* favoured, six axes (eq. (5); the per-axis inverse map);
* favoured, the physics' favoured set (maps.whole_space: the half-directions along which the
  vector drive meets (3), shipped in data/whole_as-built.npz), driven by the vector strategy it
  was measured with;
* whole-space through the learned whole-space map (``[physics] drive = "learned"``).

It prints time to 100 um, final distance and fluctuation (RMS over the last quarter), path
turning, and the velocity-error share split into the two periods after each change of
direction and the rest. Runs take about 10 minutes on two cores.

``--kinematic`` runs the same laws (the physics' u_max, a and hysteresis) on the kinematic model
instead, each with a deterministic e(u) from the maps: the shipped error maps' surrogate for the
axes (maps.surrogate), the whole-space map's fitted response of the vector drive for the
physics set, e(u) = F(u) - u, and for the learned map its own residual, F(r(u)) - u (the map
inverts its fit: what the kinematic model sees of it is the fit's self-consistency, not its
error at held-back points, which only the physics measures).

    python benchmarks/fair_comparison.py [--t-end 14] [--json OUT.json] [--kinematic]
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from stickslip_mj.closed_loop.episodes import run_physics
from stickslip_mj.closed_loop.loop_result import path_jerkiness
from stickslip_mj.closed_loop.scenario import load_scenario

WORLDS = ("paper_sim", "crossing")
SATURATIONS = ("rational", "clip")


def variant(scenario, *, directions: str, drive: str, saturation: str):
    ctrl = dataclasses.replace(scenario.controller, directions=directions, saturation=saturation)
    phys = dataclasses.replace(scenario.physics, drive=drive)
    return dataclasses.replace(scenario, controller=ctrl, physics=phys)


def kinematic_runs(scenario, t_end: float) -> list[tuple[str, object]]:
    """The three laws on the kinematic model with the maps' deterministic e(u)."""
    from controllers import simulate
    from stickslip_mj.closed_loop.episodes import make_controllers, setup_for
    from stickslip_mj.maps.calibration import InverseMap
    from stickslip_mj.maps.surrogate import SurrogateError
    from stickslip_mj.maps.whole_space import WholeSpaceData, WholeSpaceMap
    from stickslip_mj.physics.world_scene import build_navigation_model

    built = build_navigation_model(scenario.physics.preset, scenario.world)
    setup = setup_for(scenario, built=built)
    whole = WholeSpaceMap(WholeSpaceData.for_model(built), InverseMap.for_model(built), built)

    def raw(u):
        u = np.atleast_2d(u)
        return whole.forward(u) - u

    def learned(u):
        u = np.atleast_2d(u)
        return np.array([whole.forward(whole.request_for(r)[None])[0] - r for r in u])

    nav = scenario.navigation_function()
    out = []
    for label, directions, kind, err in (
            ("favoured, axes", "axes", "favoured", SurrogateError.for_model(built)),
            ("favoured, physics set", "physics", "favoured", raw),
            ("whole-space, learned map", "physics", "whole-space", learned)):
        scen = dataclasses.replace(scenario, controller=dataclasses.replace(
            scenario.controller, directions=directions))
        (law,) = make_controllers(scen, [kind], setup.u_max, built=built)
        res = simulate(scenario.world, nav, law, err, q0=scenario.start,
                       dt=scenario.physics.control_period, t_end=t_end, seed=0)
        out.append((label, res))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=14.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--kinematic", action="store_true")
    args = ap.parse_args()
    if args.kinematic:
        print(f"{'world':10s} {'shape':8s} {'law':26s} {'t100 s':>7s} {'final m':>9s} "
              f"{'turn rad/m':>10s}")
        for world in WORLDS:
            for sat in SATURATIONS:
                base = load_scenario(world)
                base = dataclasses.replace(base, controller=dataclasses.replace(
                    base.controller, saturation=sat))
                for law, r in kinematic_runs(base, args.t_end):
                    t = "never" if r.time_to_100um_s is None else f"{r.time_to_100um_s:.2f}"
                    turn = path_jerkiness(r.pose[:, :2])
                    print(f"{world:10s} {sat:8s} {law:26s} {t:>7s} {r.final_distance_m:9.2e} "
                          f"{turn:10.0f}", flush=True)
        return
    rows = []
    for world in WORLDS:
        base = load_scenario(world)
        for sat in SATURATIONS:
            axes = variant(base, directions="axes", drive="superpose", saturation=sat)
            phys = variant(base, directions="physics", drive="learned", saturation=sat)
            runs = [("favoured, axes", r) for r in run_physics(axes, ["favoured"],
                                                                t_end=args.t_end)]
            got = run_physics(phys, ["favoured", "whole-space"], t_end=args.t_end)
            runs += [("favoured, physics set", got[0]), ("whole-space, learned map", got[1])]
            for law, r in runs:
                after, steady = r.velocity_error_split()
                rows.append(dict(world=world, saturation=sat, law=law,
                                 time_to_100um_s=r.time_to_100um_s,
                                 final_distance_m=r.final_distance_m,
                                 fluctuation_m=r.fluctuation_m(), turning=r.jerkiness(),
                                 share=r.velocity_error_share(), share_after_switch=after,
                                 share_steady=steady, collided=r.collided,
                                 min_clearance_m=r.min_clearance_m))
                print(json.dumps(rows[-1]), flush=True)
    print()
    print(f"{'world':10s} {'shape':8s} {'law':26s} {'t100 s':>7s} {'final m':>9s} "
          f"{'fluct m':>9s} {'turn rad/m':>10s} {'err after sw':>12s} {'err rest':>8s}")
    for r in rows:
        t = "never" if r["time_to_100um_s"] is None else f"{r['time_to_100um_s']:.2f}"
        a = "-" if r["share_after_switch"] is None else f"{r['share_after_switch']:.1%}"
        s = "-" if r["share_steady"] is None else f"{r['share_steady']:.1%}"
        print(f"{r['world']:10s} {r['saturation']:8s} {r['law']:26s} {t:>7s} "
              f"{r['final_distance_m']:9.2e} {r['fluctuation_m']:9.2e} {r['turning']:10.0f} "
              f"{a:>12s} {s:>8s}" + ("  COLLIDED" if r["collided"] else ""))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
