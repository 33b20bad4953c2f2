"""Cost of several robots in one MuJoCo scene against their number, in one run.

For N = 1, 2, 3 and 5 robots of one scene (physics.world_scene.build_team_model), each driven
with its own sawtooth, this prints the wall time per simulated second of

* the team closed loop (closed_loop.team.run_team: the central whole-space law, the inverse map
  and the waveforms every 10 ms, the scene stepped in C, the records);
* a bare ``mujoco.rollout`` of the same scene from the same state with the loop's own voltages
  (recorded from a first run), so both step the same motion;

with the closed loop's ratio to the bare rollout, and the cost per robot against N = 1, from
which the scaling is read. One scene is one simulation, so it runs on one thread.

    python benchmarks/team_scaling.py
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
from mujoco import rollout
from overhead import best  # the best of REPEATS runs (benchmarks/overhead.py)

from controllers import Disc, MultiNavigationFunction, MultiRobotWorld, MultiWholeSpaceController
from stickslip_mj.closed_loop.loop import LoopSettings
from stickslip_mj.closed_loop.team import run_team
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.sim import place, settled_state
from stickslip_mj.physics.world_scene import build_team_model

SIM_TIME = 0.2  # s simulated per measurement
TEAMS = (1, 2, 3, 5)
RING = 0.035  # m, robots on a ring, 60 mm workspace
RADIUS = 0.012  # m


def team_world(n: int) -> tuple[MultiRobotWorld, np.ndarray, np.ndarray]:
    ang = 2 * np.pi * np.arange(n) / n + 0.3
    starts = np.column_stack([RING * np.cos(ang), RING * np.sin(ang), np.zeros(n)])
    goals = np.column_stack([0.6 * RING * np.cos(ang), 0.6 * RING * np.sin(ang), np.zeros(n)])
    world = MultiRobotWorld(Disc((0.0, 0.0), 0.06), (), (RADIUS,) * n)
    return world, starts, goals


def main() -> None:
    rows = []
    for n in TEAMS:
        world, starts, goals = team_world(n)
        built = build_team_model(["as-built"] * n, world.worlds[0])
        m = built.model
        nav = MultiNavigationFunction(world, goals, k=3.0, heading_lengths=(RADIUS,) * n)
        law = MultiWholeSpaceController(nav, np.array([0.02, 0.02, 1.0]), a=1.0)
        imap = InverseMap.for_model(built.robot_view(0))
        settings = LoopSettings(t_end=SIM_TIME)
        controls: list = []
        run = functools.partial(run_team, built, law, [imap] * n, world=world, starts=starts,
                                goals=goals, settings=settings, nthread=1)
        run(controls_out=controls)
        ctrl = np.concatenate(controls, axis=1)
        state = place(built, settled_state(built), starts)[None]
        data = mujoco.MjData(m)
        bare = best(functools.partial(rollout.rollout, m, data, state, ctrl))
        loop = best(run)
        rows.append((n, bare / SIM_TIME, loop / SIM_TIME))
    print(f"one scene, {SIM_TIME} s simulated, timestep {m.opt.timestep * 1e6:g} us, 1 thread")
    print(f"{'N':>3s} | {'bare s/sim s':>12s} | {'loop s/sim s':>12s} | {'loop/bare':>9s} | "
          f"{'per robot vs N=1':>16s}")
    one = rows[0][2]
    for n, bare, loop in rows:
        print(f"{n:3d} | {bare:12.2f} | {loop:12.2f} | {loop / bare:9.3f} | "
              f"{loop / n / one:16.3f}")
    ns = np.array([r[0] for r in rows], float)
    slope, icpt = np.polyfit(ns, [r[2] for r in rows], 1)
    print(f"closed loop: {icpt:.2f} s + {slope:.2f} s per robot, per simulated second "
          f"(least squares over N)")


if __name__ == "__main__":
    main()
