"""Cost of several robots in one MuJoCo scene against their number, in one run.

For N = 1, 2, 3 and 5 robots of one scene (physics.world_scene.build_team_model), each driven
with its own sawtooth, this prints the wall time per simulated second of

* the team closed loop (closed_loop.team.run_team: the central whole-space law, the inverse map
  and the waveforms every 10 ms, the scene stepped in C, the records);
* a bare ``mujoco.rollout`` of the same scene from the same state with the loop's own voltages
  (recorded from a first run), so both step the same motion;

with the closed loop's ratio to the bare rollout, and the cost per robot against N = 1, from
which the scaling is read. One scene is one simulation, so it runs on one thread.

Then, for N = 3 and 5 robots far apart (no bumper near another, nothing near the wall), the
same motion stepped apart: each robot's own one-robot model (build_team_model of its preset
alone) in one ``mujoco.rollout.Rollout`` batch, on 1 and on 2 threads, from the team's state
and with the team's voltages. It prints the largest |qpos| difference from the one scene over
every step of SPLIT_TIME (bits: 0 is the promise a hand-over between the two would need), with
the warm start on (the default) and off, with MuJoCo's automatic choice of the constraint
Jacobian (the default) and dense, and the speed-up of the split stepping over the one scene.
Two things couple the robots of one scene: MuJoCo solves each island (here each robot) alone,
but decides once for the whole scene whether to warm-start the solver (from the last step's
accelerations, or from the unconstrained ones: the lower total cost), and it makes the
Jacobian sparse from nv = 60 (a team of 5) while a robot alone (nv = 12) has it dense.

    python benchmarks/team_scaling.py [--split-only]
"""

from __future__ import annotations

import argparse
import functools
import time

import mujoco
import numpy as np
from mujoco import rollout
from overhead import REPEATS, best  # the best of REPEATS runs (benchmarks/overhead.py)

from controllers import Disc, MultiRobotWorld, TeamNavigationFunction, WholeSpaceController
from stickslip_mj.closed_loop.loop import LoopSettings
from stickslip_mj.closed_loop.team import run_team
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.drive import axis_weights
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import place, settled_state
from stickslip_mj.physics.world_scene import build_team_model

SIM_TIME = 0.2  # s simulated per measurement
TEAMS = (1, 2, 3, 5)
RING = 0.035  # m, robots on a ring, 60 mm workspace
RADIUS = 0.012  # m
# (N, warm start, dense Jacobian): the defaults, then each coupling switched off in turn.
SPLIT_ROWS = ((3, True, False), (3, False, False), (5, True, False), (5, False, False),
              (5, False, True))
SPLIT_TIME = 0.05  # s simulated for the bit check and the split timing
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def team_world(n: int) -> tuple[MultiRobotWorld, np.ndarray, np.ndarray]:
    ang = 2 * np.pi * np.arange(n) / n + 0.3
    starts = np.column_stack([RING * np.cos(ang), RING * np.sin(ang), np.zeros(n)])
    goals = np.column_stack([0.6 * RING * np.cos(ang), 0.6 * RING * np.sin(ang), np.zeros(n)])
    world = MultiRobotWorld(Disc((0.0, 0.0), 0.06), (), (RADIUS,) * n)
    return world, starts, goals


def sawtooth_controls(built: BuiltModel, nstep: int) -> np.ndarray:
    """Robot k driven by a 120 V sawtooth at 300 + 150 k Hz along axis k mod 3, (nstep, nu)."""
    t = np.arange(nstep) * built.model.opt.timestep
    ctrl = np.zeros((nstep, built.model.nu))
    for k, slot in enumerate(built.robots):
        saw = 2 * ((t * (300 + 150 * k)) % 1.0) - 1
        w = axis_weights(slot.preset.robot)[k % 3]
        ctrl[:, built.address(k).channels] = np.clip(120 * saw[:, None] * w[None], -150, 150)
    return ctrl


def joint_map(team: BuiltModel, k: int, one: BuiltModel) -> list[tuple[int, int, int, int, int]]:
    """Robot k's joints in the team and in its own model, by name.

    Returns:
        (team qpos address, own qpos address, nq, team dof address, own dof address) a joint.
    """
    out = []
    for j in range(one.model.njnt):
        jo = one.model.joint(j)
        jt = team.model.joint(team.robots[k].prefix + jo.name)
        nq = {0: 7, 1: 4}.get(int(jo.type[0]), 1)
        out.append((int(jt.qposadr[0]), int(jo.qposadr[0]), nq, int(jt.dofadr[0]),
                    int(jo.dofadr[0])))
    return out


def split_state(team: BuiltModel, state: np.ndarray, k: int, one: BuiltModel) -> np.ndarray:
    """Robot k's part of the team's full physics state, as its own model's state."""
    tm, om = team.model, one.model
    td, od = mujoco.MjData(tm), mujoco.MjData(om)
    mujoco.mj_setState(tm, td, state, FULL)
    for tq, oq, nq, tv, ov in joint_map(team, k, one):
        od.qpos[oq:oq + nq] = td.qpos[tq:tq + nq]
        nv = {7: 6, 4: 3}.get(nq, 1)
        od.qvel[ov:ov + nv] = td.qvel[tv:tv + nv]
    for a in range(om.nu):
        ta = tm.actuator(team.robots[k].prefix + om.actuator(a).name).id
        od.act[om.actuator_actadr[a]] = td.act[tm.actuator_actadr[ta]]
    od.time = td.time
    out = np.zeros(mujoco.mj_stateSize(om, FULL))
    mujoco.mj_getState(om, od, out, FULL)
    return out


def split_row(n: int, *, warmstart: bool, dense: bool) -> tuple[float, float, float, float]:
    """The one scene against the robots stepped apart.

    Returns:
        The largest |qpos| difference over every step (m), and the split stepping's speed-up
        over the one scene on 1 thread (CPU time, then wall time) and on 2 threads (wall time).
    """
    world, starts, _ = team_world(n)
    presets = ["as-built"] * n
    team = build_team_model(presets, world.worlds[0])
    ones = [build_team_model([p], None) for p in presets]
    for b in [team, *ones]:
        if not warmstart:
            b.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
        if dense:  # the default (mjJAC_AUTO) is sparse from nv = 60: a team of 5, not a robot
            b.model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    nstep = int(round(SPLIT_TIME / team.model.opt.timestep))
    ctrl = sawtooth_controls(team, nstep)
    state = place(team, settled_state(team), starts)
    init = np.stack([split_state(team, state, k, o) for k, o in enumerate(ones)])
    ctrl1 = np.stack([ctrl[:, team.address(k).channels] for k in range(n)])
    models = [o.model for o in ones]

    def one_scene():
        return rollout.rollout(team.model, mujoco.MjData(team.model), state[None], ctrl[None],
                               initial_warmstart=np.zeros((1, team.model.nv)))[0]

    def apart(r: rollout.Rollout, nthread: int):
        return r.rollout(models, [mujoco.MjData(models[0]) for _ in range(nthread)], init,
                         ctrl1, initial_warmstart=np.zeros((n, models[0].nv)))[0]

    joint = one_scene()
    worst = 0.0
    with rollout.Rollout(nthread=2) as r2, rollout.Rollout(nthread=1) as r1:
        split = apart(r2, 2)
        for k, o in enumerate(ones):
            for tq, oq, nq, _, _ in joint_map(team, k, o):
                diff = joint[0, :, 1 + tq:1 + tq + nq] - split[k, :, 1 + oq:1 + oq + nq]
                worst = max(worst, float(np.abs(diff).max()))
        # Interleaved: each round times the three in turn, the best of REPEATS rounds each;
        # wall time, and CPU time for the two on one thread (the machine is shared).
        runs = (one_scene, functools.partial(apart, r1, 1), functools.partial(apart, r2, 2))
        wall, cpu = np.full(3, np.inf), np.full(3, np.inf)
        for _ in range(REPEATS):
            for i, fn in enumerate(runs):
                t, c = time.perf_counter(), time.process_time()
                fn()
                wall[i] = min(wall[i], time.perf_counter() - t)
                cpu[i] = min(cpu[i], time.process_time() - c)
    return worst, cpu[0] / cpu[1], wall[0] / wall[1], wall[0] / wall[2]


def split_table() -> None:
    print(f"\nrobots far apart stepped apart (own one-robot models, one Rollout batch) against "
          f"one scene, {SPLIT_TIME} s simulated, interleaved, best of {REPEATS}:")
    print(f"{'N':>3s} | {'warm start':>10s} | {'jacobian':>8s} | {'max |dqpos| (m)':>15s} | "
          f"{'1 thread, CPU':>13s} | {'1 thread, wall':>14s} | {'2 threads, wall':>15s} | "
          f"{'2 free cores, at most':>21s}")
    for n, warm, dense in SPLIT_ROWS:
        t0 = time.perf_counter()
        worst, c1, s1, s2 = split_row(n, warmstart=warm, dense=dense)
        # On two free cores the batch of n robots takes ceil(n / 2) robots' time.
        bound = c1 * n / -(-n // 2)
        print(f"{n:3d} | {'on' if warm else 'off':>10s} | {'dense' if dense else 'auto':>8s} | "
              f"{worst:15.3e} | {c1:13.2f} | {s1:14.2f} | {s2:15.2f} | {bound:21.2f}   "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split-only", action="store_true", help="only the split-stepping table")
    if ap.parse_args().split_only:
        split_table()
        return
    rows = []
    for n in TEAMS:
        world, starts, goals = team_world(n)
        built = build_team_model(["as-built"] * n, world.worlds[0])
        m = built.model
        nav = TeamNavigationFunction(world, goals, k=3.0, heading_lengths=(RADIUS,) * n)
        law = WholeSpaceController(nav, np.array([0.02, 0.02, 1.0]), a=1.0)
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
    split_table()


if __name__ == "__main__":
    main()
