"""Timing of a 21 x 21 xy error map: one core against all cores, and the share outside stepping.

The map's cost is one fixed-length simulation per grid point (every run is the same
soft start + settle + window), so a subset of rows, timed, extrapolates linearly to the full
grid: ``--rows 21`` times the whole map. The bare reference is ``mujoco.rollout`` on the same
channel voltages (generated here exactly as ``sim.run_open_loop`` does) from the same settled
state, in chunks of 20 ms, without recording or checks; the share outside MuJoCo's stepping is
1 - bare / pipeline at the same thread count (it can come out negative: the pipeline's
persistent ``mujoco.batch`` steps faster than ``mujoco.rollout`` with its full state output), and
the waveform generation, the main Python work, is timed alone. Prints tables; asserts nothing.

    python benchmarks/errormap_timing.py [--preset as-built] [--rows 2]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_errors, plane_requests
from stickslip_mj.physics.drive import Drive
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import _scaled, settled_state

# Requests as fractions of the calibrated limits: favoured, mixed in xy, and with rotation.
EPISODES = ((0.55, 0, 0), (0, -0.65, 0), (0, 0, 0.45), (0.35, 0.55, 0), (-0.7, 0.3, 0),
            (0.45, 0, 0.3), (0, 0.4, -0.5))


def controls(built, cmds, timing):
    """Channel voltages of each run, (n, nstep, 6), as run_open_loop generates them."""
    dt = built.model.opt.timestep
    total = int(round(timing.duration / dt)) // 5 * 5
    sub = max(5, int(round(0.25e-3 / dt)) // 5 * 5)
    out = np.empty((len(cmds), total, 6))
    for i, c in enumerate(cmds):
        drive = Drive(built.preset.robot, built.preset.amplifier)
        j = 0
        while j < total:
            m = min(sub, total - j)
            share = min(1.0, (j + m) * dt / timing.soft_start)
            out[i, j:j + m] = drive.generate({a: _scaled(x, share) for a, x in c.items()}, m, dt)
            j += m
    return out


def bare(built, ctrl, nthread):
    """Seconds for mujoco.rollout to step every run through ``ctrl``."""
    m = built.model
    s0 = settled_state(built)
    state = np.tile(s0, (ctrl.shape[0], 1))
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    chunk = int(round(0.02 / m.opt.timestep))
    t = time.perf_counter()
    for k in range(0, ctrl.shape[1], chunk):
        st, _ = mj_rollout.rollout(m, datas, state, ctrl[:, k:k + chunk])
        state = st[:, -1]
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="as-built")
    p.add_argument("--rows", type=int, default=2, help="rows of the 21 x 21 grid to time")
    p.add_argument("--surrogate", nargs="+", metavar="ERRORMAP.npz",
                   help="also compare the surrogate built from these maps with the physics")
    args = p.parse_args()
    built = build_model(args.preset)
    inv = InverseMap.for_model(built)
    _, _, req = plane_requests(inv, "xy", 21)
    sub = req[:: max(1, 21 // args.rows)][: args.rows].reshape(-1, 3)
    n = len(sub)
    ncpu = os.cpu_count() or 1
    timing = inv.calibration.timing
    nstep = int(round(timing.duration / built.model.opt.timestep))
    rows = []
    for nthread in sorted({1, ncpu}):
        t = time.perf_counter()
        measure_errors(built, inv, sub, nthread=nthread)
        rows.append((nthread, time.perf_counter() - t))
    t = time.perf_counter()
    ctrl = controls(built, [inv.commands(u) for u in sub], timing)
    t_ctrl = time.perf_counter() - t  # the Python-side waveform generation the pipeline does
    t_bare = bare(built, ctrl, ncpu)
    scale = 441 / n
    print(f"preset {args.preset}, {n} of 441 grid points timed ({args.rows} rows), "
          f"{nstep} steps each ({timing.duration * 1e3:.0f} ms simulated), {ncpu} cores")
    print(f"{'threads':>8} {'subset (s)':>11} {'21x21 (s, extrapolated)':>24} "
          f"{'us / sim-step':>14} {'speed-up':>9}")
    for nthread, t in rows:
        print(f"{nthread:>8} {t:11.2f} {t * scale:24.1f} {t / (n * nstep) * 1e6 * nthread:14.2f}"
              f" {rows[0][1] / t:9.2f}")
    t_all = rows[-1][1]
    print(f"bare mujoco.rollout, {ncpu} threads: {t_bare:.2f} s "
          f"({t_bare * scale:.1f} s for 21x21); share of the pipeline outside MuJoCo's stepping "
          f"= {1 - t_bare / t_all:.1%}")
    print(f"waveform generation alone (Python, 1 core): {t_ctrl:.2f} s = "
          f"{t_ctrl / rows[0][1]:.1%} of the 1-thread pipeline")
    if args.surrogate:
        surrogate_table(built, inv, args.surrogate, EPISODES)


def surrogate_table(built, inv, paths, episodes, duration=0.1):
    """Displacement over ``duration`` after the settle: physics, surrogate, and no-error model."""
    from stickslip_mj.maps.errormap_result import ErrorMapResult
    from stickslip_mj.maps.measure import Timing, measure
    from stickslip_mj.maps.surrogate import SurrogateError

    sur = SurrogateError([ErrorMapResult.load(p) for p in paths])
    lim = inv.u_limits
    u = np.array(episodes) * lim
    t = Timing(settle=inv.calibration.timing.settle, window=duration)
    phys = measure(built, [inv.commands(x) for x in u], timing=t).velocity * duration
    pred = (u + sur(u)) * duration
    ideal = u * duration
    sc = np.array([1e6, 1e6, 1e3])
    print(f"\nsurrogate vs physics, {duration * 1e3:.0f} ms episodes after the settle "
          f"(um, um, mrad)")
    print(f"{'u / u_limits':>22} {'physics':>26} {'surrogate':>26} {'|err| surr.':>12} "
          f"{'|err| no-error':>15}")
    L = built.preset.robot.leg_radius
    w = np.array([1.0, 1.0, L])
    for f, a, b, c in zip(episodes, phys, pred, ideal, strict=True):
        es = np.linalg.norm((a - b) * w) * 1e6
        ei = np.linalg.norm((a - c) * w) * 1e6
        print(f"{str(f):>22} {np.array2string(a * sc, precision=1):>26} "
              f"{np.array2string(b * sc, precision=1):>26} {es:12.1f} {ei:15.1f}")


if __name__ == "__main__":
    main()
