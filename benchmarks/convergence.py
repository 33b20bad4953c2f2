"""Numerical convergence of the stick-slip step: the settings studied jointly, with their cost.

Joint grid: timestep x impratio (1e8, the default, and 1e6; the friction rows are deadbeat at
every timestep, model.friction_solref), then at the default timestep the integrator, a no-slip
pass, the constraint solver (Newton, CG, PGS) x its tolerance, the iteration cap, and each
disable flag (mjDSBL_*). For each setting the step per cycle is measured for four drives (x at
600 Hz and 1000 Hz, 150 V; x at 350 Hz, 90 V; theta at 600 Hz, 150 V; nominal robot) with the
largest platform lift and the cost (us of wall time per simulated step, one thread).
The reference is the finest setting (smallest timestep, impratio 1e8). The default
(stickslip_mj.physics.params.Numerics) must be the cheapest setting whose steps lie within 2% of the
reference at the regular drive points (x 350 Hz 90 V, theta 600 Hz); x at 600 Hz and 1000 Hz lie
in the rocking regime, where the mean step over a window depends on the last bits of the state
(shown by perturbing the timestep by one part in 1e12), so their spread is printed instead.

The cost column is the wall time of the measurement itself. The machine is shared, so a second
table gives the rows at the default timestep and impratio against the default: their drift at
all four drives, and their cost as a ratio to the default's from short measurements of each
setting taken in turn (interleaved, CPU time, median over ROUNDS), which is the cost to compare; the
default repeated as a row of its own (PGS, tolerance 1e-6) shows that ratio's noise. The
per-step contact behaviour (feet at rest stick every step, tests/physics/test_contact.py) is a
separate requirement for adopting a setting: `--contact` prints it for the solver rows.

    python benchmarks/convergence.py [--quick] [--contact] [--cost-only]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from friction_rows import at_rest  # per step at rest at 0 V (benchmarks/friction_rows.py)

from stickslip_mj.maps.locomotion import DriveSetting
from stickslip_mj.maps.measure import Timing, measure
from stickslip_mj.physics.drive import Axis
from stickslip_mj.physics.model import BuiltModel, build_model
from stickslip_mj.physics.params import SOLVERS, Numerics, get_preset

DRIVES = (DriveSetting.single(Axis.X, 600, 150), DriveSetting.single(Axis.X, 350, 90),
          DriveSetting.single(Axis.THETA, 600, 150), DriveSetting.single(Axis.X, 1000, 150))
LABELS = ("x 600 Hz um", "x 350/90V um", "th 600 mrad", "x 1 kHz um")
SCALE = (1e6, 1e6, 1e3, 1e6)
REGULAR = [1, 2]  # the points held to the 2% rule (x 600 Hz and 1 kHz are in the rocking regime)
TIMING = Timing()  # the measurement's own (the calibration's): soft start, settling, window
# The interleaved cost: the x 350 Hz drive for 10 ms (5000 steps at 2 us), every setting in
# turn, ROUNDS times; the median of each round's ratio to the default.
COST_TIMING = Timing(soft_start=0.005, settle=0.0, window=0.005)
ROUNDS = 15
# Features the model does not use (no equality, no joint limit, no frictionloss, no parent-child
# contact filtering to do with explicit foot pairs, a handful of geoms, no Euler damping under
# implicitfast, no convex-mesh collision), then the ones it does: the clamp of ctrl to the rated
# voltage, the warm start, islands (one robot: one island), the sensors (no physics; the records).
UNUSED_FLAGS = ("equality", "limit", "frictionloss", "filterparent", "midphase", "refsafe",
                "eulerdamp", "nativeccd", "autoreset")
USED_FLAGS = ("clampctrl", "warmstart", "island", "sensor")


def disable_bits(names: tuple[str, ...]) -> int:
    """MuJoCo's disableflags for these mjDSBL_ names (lower case, without the prefix)."""
    bits = 0
    for name in names:
        bits |= int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{name.upper()}"))
    return bits


def build(kw: dict) -> BuiltModel:
    """The nominal robot at these settings (Numerics fields, and ``disable``: flag names)."""
    numerics = {k: v for k, v in kw.items() if k != "disable"}
    built = build_model(get_preset("nominal").with_numerics(**numerics))
    built.model.opt.disableflags |= disable_bits(kw.get("disable", ()))
    return built


def run(kw: dict) -> tuple[np.ndarray, float, float]:
    """Steps, largest lift (m) and cost (us per simulated step) at these settings."""
    built = build(kw)
    t = time.perf_counter()
    res = measure(built, DRIVES, timing=TIMING, nthread=1)
    wall = time.perf_counter() - t
    nstep = len(DRIVES) * TIMING.duration / built.model.opt.timestep
    return res.step_per_cycle, float(res.max_lift.max()), wall / nstep * 1e6


def interleaved_cost(settings: list[dict], default: int) -> np.ndarray:
    """Each setting's cost per step over the default's, measured in turn, ROUNDS rounds.

    The cost is the process's CPU time (time.process_time), not the wall time: on a shared
    machine the wall time also counts the waits for a core. Each round gives each setting's
    ratio to the default's of the same round; the result is the median over the rounds.
    """
    models = [build(kw) for kw in settings]
    cpu = np.zeros((ROUNDS + 1, len(models)))
    for r in range(ROUNDS + 1):  # round 0 settles every model (kept by sim.settled_state)
        for i, built in enumerate(models):
            t = time.process_time()
            measure(built, DRIVES[1:2], timing=COST_TIMING, nthread=1)
            cpu[r, i] = (time.process_time() - t) * built.model.opt.timestep
    return np.median(cpu[1:] / cpu[1:, default:default + 1], axis=0)


def label(kw: dict) -> str:
    """One setting as ``key=value, ...``."""
    def value(v) -> str:
        return "+".join(v) if isinstance(v, tuple) else v if isinstance(v, str) else f"{v:g}"
    return ", ".join(f"{k}={value(v)}" for k, v in kw.items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer values")
    ap.add_argument("--contact", action="store_true",
                    help="also the per-step contact at rest of the solver rows")
    ap.add_argument("--cost-only", action="store_true",
                    help="only the interleaved cost of the rows at the default timestep")
    args = ap.parse_args()
    d = Numerics()
    print(f"defaults: {d}")
    dts = [0.5e-6, 1e-6, 2e-6, 5e-6, 10e-6] if not args.quick else [1e-6, 2e-6, 5e-6]
    settings = [dict(timestep=h, impratio=imp) for h in dts for imp in (1e8, 1e6)]
    base = dict(timestep=d.timestep, impratio=d.impratio)
    settings += [dict(base, integrator="Euler"), dict(base, integrator="RK4"),
                 dict(base, noslip_iterations=3)]
    solver_rows = [dict(base, solver=s, tolerance=tol) for s in SOLVERS
                   for tol in (1e-10, 1e-8, 1e-6)]
    solver_rows += [dict(base, solver="CG", iterations=200), dict(base, solver="PGS", iterations=3)]
    flag_rows = [dict(base, disable=(f,)) for f in UNUSED_FLAGS + USED_FLAGS]
    flag_rows += [dict(base, disable=UNUSED_FLAGS), dict(base, solver="PGS", disable=UNUSED_FLAGS)]
    settings += solver_rows + flag_rows
    default = settings.index(base)
    near = [i for i, kw in enumerate(settings)
            if kw["timestep"] == d.timestep and kw["impratio"] == d.impratio]
    ratio = dict(zip(near, interleaved_cost([settings[i] for i in near], near.index(default)),
                     strict=True))
    if args.cost_only:
        print(f"cost per step over the default's, interleaved (CPU time, median of {ROUNDS}):")
        for i in near:
            print(f"{label(settings[i]):>60s} | {ratio[i]:6.3f}")
        return
    print(f"reference: {settings[0]}")
    head = " | ".join(f"{lab:>12s}" for lab in LABELS)
    print(f"{'setting':>52s} | {head} | {'dev (reg.)':>10s} | {'lift um':>7s} | "
          f"{'us/step':>7s} | {'RT':>5s}")
    ref = None
    rows = []
    for kw in settings:
        steps, lift, cost = run(kw)
        ref = steps if ref is None else ref
        rows.append((kw, steps, lift, cost))
        dev = np.max(np.abs(steps[REGULAR] / ref[REGULAR] - 1))
        cells = " | ".join(f"{s * k:12.4f}" for s, k in zip(steps, SCALE, strict=True))
        rt = kw["timestep"] * 1e6 / cost
        print(f"{label(kw):>52s} | {cells} | {dev:10.2%} | {lift * 1e6:7.3f} | {cost:7.2f} | "
              f"{rt:5.3f}", flush=True)
    # The rows at the default timestep against the default itself: the drift a change of
    # solver, tolerance or flag would bring, all four drives, and the interleaved cost.
    own = rows[default][1]
    print(f"\nagainst the default ({label(base)}), cost interleaved (CPU time, median of "
          f"{ROUNDS}):")
    print(f"{'setting':>60s} | {'x 350/90V':>10s} | {'th 600':>10s} | {'x 600 Hz':>10s} | "
          f"{'x 1 kHz':>10s} | {'cost/default':>12s}" + (" | rest |Ft|/muFn | foot um/s"
                                                        if args.contact else ""))
    for i in near:
        kw, steps = rows[i][:2]
        rel = steps / own - 1
        cells = " | ".join(f"{rel[j]:+10.2e}" for j in (1, 2, 0, 3))
        extra = ""
        if args.contact and (kw in solver_rows or i == default):
            f_ratio, speed = at_rest(build(kw))
            extra = f" | {f_ratio:15.1e} | {speed * 1e6:9.2e}"
        print(f"{label(kw):>60s} | {cells} | {ratio[i]:12.3f}{extra}", flush=True)
    # Sensitivity of the rocking-regime point to the last bits of the timestep.
    spread = []
    for eps in (0.0, 1e-12, -1e-12, 2e-12):
        h = d.timestep * (1 + eps)
        built = build_model(get_preset("nominal").with_numerics(timestep=h))
        r = measure(built, DRIVES[3:], timing=Timing(window=0.1), nthread=1)
        spread.append(r.step_per_cycle[0])
    s = np.array(spread) * 1e6
    print(f"\nx 1 kHz, 150 V, 0.1 s window, timestep x (1 + {{0, 1e-12, -1e-12, 2e-12}}): "
          f"{', '.join(f'{v:.3f}' for v in s)} um (spread {np.ptp(s) / s.mean():.1%})")


if __name__ == "__main__":
    main()
