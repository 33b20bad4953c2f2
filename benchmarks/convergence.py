"""Numerical convergence of the stick-slip step, one setting at a time around the defaults.

The settings: timestep, contact time constant, impratio, no-slip iterations, solver tolerance.

For each setting the step per cycle is measured for three drives (x at 600 Hz and 1000 Hz,
theta at 600 Hz, all at 150 V, nominal robot) and compared with the finest value of that
setting. The defaults (stickslip_mj.params.Numerics) must be the cheapest settings whose steps lie
within 2% of the finest. Prints a table; `--quick` runs fewer values.

    python benchmarks/convergence.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip_mj.drive import Axis
from stickslip_mj.laws import DriveSetting, measure
from stickslip_mj.model import build_model
from stickslip_mj.params import Numerics, get_preset

DRIVES = (DriveSetting.single(Axis.X, 600, 150), DriveSetting.single(Axis.X, 1000, 150),
          DriveSetting.single(Axis.THETA, 600, 150))
LABELS = ("x 600 Hz [um]", "x 1000 Hz [um]", "theta 600 Hz [mrad]")
SCALE = (1e6, 1e6, 1e3)


def steps_for(**numerics) -> tuple[np.ndarray, float, float]:
    preset = get_preset("nominal").with_numerics(**numerics)
    built = build_model(preset)
    t = time.perf_counter()
    res = measure(built, DRIVES, nthread=2)
    wall = time.perf_counter() - t
    lift = max(r.max_lift for r in res)
    return np.array([r.step_per_cycle for r in res]), wall, lift


def study(name: str, values, fixed: dict, finest_first: bool = True) -> list[tuple]:
    rows = []
    for v in values:
        kw = dict(fixed)
        kw.update(v if isinstance(v, dict) else {name: v})
        steps, wall, lift = steps_for(**kw)
        rows.append((v, steps, wall, lift))
    ref = rows[0][1] if finest_first else rows[-1][1]
    print(f"\n{name} (reference: {rows[0][0] if finest_first else rows[-1][0]})")
    head = " | ".join(f"{lab:>18s}" for lab in LABELS)
    print(f"{'value':>28s} | {head} | {'max dev':>8s} | {'wall s':>6s} | {'lift um':>7s}")
    for v, steps, wall, lift in rows:
        dev = np.max(np.abs(steps / ref - 1))
        cells = " | ".join(f"{s * k:18.4f}" for s, k in zip(steps, SCALE, strict=True))
        print(f"{str(v):>28s} | {cells} | {dev:8.2%} | {wall:6.2f} | {lift * 1e6:7.3f}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer values")
    args = ap.parse_args()
    d = Numerics()
    print(f"defaults: {d}")
    base = dict(timestep=d.timestep, solref_timeconst=d.solref_timeconst, impratio=d.impratio,
                noslip_iterations=d.noslip_iterations, tolerance=d.tolerance)
    # Timestep halving, contact time constant at its floor of two timesteps each time.
    dts = [0.5e-6, 1e-6, 2e-6, 4e-6] if not args.quick else [1e-6, 2e-6, 4e-6]
    study("timestep", [dict(timestep=h, solref_timeconst=2 * h) for h in dts], base)
    study("solref_timeconst", [2e-6, 4e-6, 8e-6, 16e-6, 32e-6],
          dict(base, timestep=1e-6))
    study("impratio", [1000, 300, 100, 30, 10], base)
    study("noslip_iterations", [3, 1, 0], base)
    study("tolerance", [1e-12, 1e-10, 1e-8, 1e-6], base)


if __name__ == "__main__":
    main()
