"""Cost of the closed loop against a bare rollout of the same controls, in one run.

The loop (controller, inverse map, waveform generation, chunked batch rollouts, contact checks,
recording) runs one robot on the short physics scenario; its channel voltages are kept and
replayed by a bare `mujoco.rollout` of the same navigation-scene model from the same initial
state. Prints wall time per simulated second for both, the loop's overhead (target <= 15%) and
the real-time factor.

    python benchmarks/closed_loop.py [--t-end S]
"""

from __future__ import annotations

import argparse
import pathlib
import time

import mujoco
import numpy as np
from mujoco import rollout

from stickslip_mj.closed_loop.episodes import make_controllers, setup_for
from stickslip_mj.closed_loop.loop import LoopSettings, run_closed_loop
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import place, settled_state
from stickslip_mj.physics.world_scene import build_navigation_model

SCENARIO = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "physics_short.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.5)
    args = ap.parse_args()
    sc = load_scenario(SCENARIO)
    setup = setup_for(sc, t_end=args.t_end)
    built = build_navigation_model(setup.preset, sc.world)
    imap = InverseMap.for_model(build_model(setup.preset))
    rows = []
    for kind in ("favoured", "whole-space"):
        ctrl = make_controllers(sc, [kind], setup.u_max)
        controls: list = []
        t = time.perf_counter()
        run_closed_loop([built], ctrl, [imap], world=sc.world, start=sc.start, goal=sc.goal,
                        settings=LoopSettings(t_end=args.t_end), nthread=1,
                        controls_out=controls)
        loop = time.perf_counter() - t
        u = np.concatenate(controls, axis=1)
        m = built.model
        state = place(built, settled_state(built), sc.start)[None]
        data = mujoco.MjData(m)
        t = time.perf_counter()
        rollout.rollout(m, data, state, u)
        bare = time.perf_counter() - t
        rows.append((kind, u.shape[1] * m.opt.timestep, loop, bare))
    print(f"short scenario, one robot, control period {LoopSettings().control_period * 1e3:g} ms,"
          f" timestep {built.model.opt.timestep * 1e6:g} us")
    print(f"{'controller':>12s} | {'sim s':>5s} | {'loop wall/sim s':>15s} | "
          f"{'bare rollout wall/sim s':>23s} | {'overhead':>8s} | {'RTF':>6s}")
    for kind, sim_t, loop, bare in rows:
        print(f"{kind:>12s} | {sim_t:5.2f} | {loop / sim_t:15.2f} | {bare / sim_t:23.2f} | "
              f"{loop / bare - 1:+8.1%} | {sim_t / loop:6.3f}")


if __name__ == "__main__":
    main()
