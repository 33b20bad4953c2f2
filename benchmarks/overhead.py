"""Cost of the episode runner against bare MuJoCo, in one run.

* microseconds per simulated step of `run_open_loop` (waveform generation, chunked batch
  rollouts, recording, checks) against a bare `mujoco.rollout` of the same model, initial state
  and controls (controls generated beforehand, nothing recorded but the state it returns);
* batched runs on 2 threads against 1;
* the real-time factor at the default settings;
* the bare rollout at the default solver (PGS) against Newton at tolerance 1e-10, the former
  default (docs/solver.md), interleaved.

    python benchmarks/overhead.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout

from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop, settled_state

SIM_TIME = 0.2  # s per simulation
REPEATS = 3


def best(fn) -> float:
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def best_interleaved(fns, rounds: int = 2 * REPEATS) -> list[float]:
    """The best time of each function, called in turn ``rounds`` times (a shared machine)."""
    times = [[] for _ in fns]
    for _ in range(rounds):
        for fn, ts in zip(fns, times, strict=True):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
    return [min(ts) for ts in times]


def main() -> None:
    built = build_model("as-built")
    m = built.model
    dt = m.opt.timestep
    n = int(round(SIM_TIME / dt))
    cmd = {Axis.X: AxisCommand.stepping(1000.0, 150.0, 1)}
    ctrl = Drive(built.preset.robot, built.preset.amplifier).generate(cmd, n, dt)[None]
    state = settled_state(built)[None]
    data = [mujoco.MjData(m) for _ in range(2)]

    bare = best(lambda: rollout.rollout(m, data[0], state, ctrl))
    ours = best(lambda: run_open_loop(built, cmd, SIM_TIME))
    print(f"one simulation, {SIM_TIME} s simulated = {n} steps of {dt * 1e6:g} us")
    print(f"{'':32s} | {'us/step':>8s} | {'ratio':>6s}")
    print(f"{'bare mujoco.rollout':32s} | {bare / n * 1e6:8.3f} | {1.0:6.3f}")
    print(f"{'run_open_loop (record every 5)':32s} | {ours / n * 1e6:8.3f} | {ours / bare:6.3f}")
    rec1 = best(lambda: run_open_loop(built, cmd, SIM_TIME, record_every=1))
    print(f"{'run_open_loop (record every 1)':32s} | {rec1 / n * 1e6:8.3f} | {rec1 / bare:6.3f}")
    print(f"runner overhead: {ours / bare - 1:+.1%} (target <= 15%)")

    nb = 4
    cmds = [{Axis.X: AxisCommand.stepping(400.0 + 200 * i, 150.0, 1)} for i in range(nb)]
    one = best(lambda: run_open_loop(built, cmds, SIM_TIME, nthread=1))
    two = best(lambda: run_open_loop(built, cmds, SIM_TIME, nthread=2))
    ctrls = np.concatenate([Drive(built.preset.robot, built.preset.amplifier)
                            .generate(c, n, dt)[None] for c in cmds])
    states = np.repeat(state, nb, axis=0)
    with rollout.Rollout(nthread=2) as r2:
        bare2 = best(lambda: r2.rollout(m, data, states, ctrls))
    print(f"\nbatch of {nb} simulations")
    print(f"{'':32s} | {'wall s':>7s} | {'us/step/sim':>11s}")
    print(f"{'run_open_loop, 1 thread':32s} | {one:7.3f} | {one / (n * nb) * 1e6:11.3f}")
    print(f"{'run_open_loop, 2 threads':32s} | {two:7.3f} | {two / (n * nb) * 1e6:11.3f}")
    print(f"{'bare Rollout(nthread=2)':32s} | {bare2:7.3f} | {bare2 / (n * nb) * 1e6:11.3f}")
    print(f"speed-up of 2 threads over 1: {one / two:.2f}x (target >= 1.8x)")
    print(f"\nreal-time factor at the default settings (one core): {SIM_TIME / ours:.3f} "
          f"(1 s of robot motion takes {ours / SIM_TIME:.1f} s)")

    newton = build_model(built.preset.with_numerics(solver="Newton", tolerance=1e-10))
    nstate = settled_state(newton)[None]
    ndata = mujoco.MjData(newton.model)
    pgs_t, newton_t = best_interleaved([lambda: rollout.rollout(m, data[0], state, ctrl),
                                        lambda: rollout.rollout(newton.model, ndata, nstate, ctrl)])
    num = built.preset.numerics
    print(f"\nbare mujoco.rollout, same controls, interleaved (best of {2 * REPEATS})")
    print(f"{'':32s} | {'us/step':>8s} | {'ratio':>6s}")
    print(f"{f'{num.solver} {num.tolerance:g} (default)':32s} | {pgs_t / n * 1e6:8.3f} | "
          f"{pgs_t / newton_t:6.3f}")
    print(f"{'Newton 1e-10 (former default)':32s} | {newton_t / n * 1e6:8.3f} | {1.0:6.3f}")


if __name__ == "__main__":
    main()
