"""MuJoCo's step against the exact Coulomb reference where the 1-D reduction holds (rocking off).

The reference (stickslip_mj.validation.reference) has no tilt: it is the robot reduced to one
axis. With the platform's pitch and roll inertia raised 1000x (the rocking switched off, as in
benchmarks/reference_check.py) MuJoCo should agree with it; the deficit that remains is the
friction numerics'. Printed for model 0.2.0's friction rows (damped as the normal row,
impratio 100: the stuck feet chatter, benchmarks/friction_rows.py) and for this model's
(deadbeat friction rows, impratio 1e8), over 15-150 V and 50-600 Hz (x axis, nominal), and with
the rocking on for this model.

    python benchmarks/coulomb_deficit.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from friction_rows import old_rows

from stickslip_mj.maps.locomotion import DriveSetting
from stickslip_mj.maps.measure import measure
from stickslip_mj.physics.drive import Axis
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation import reference

FREQUENCIES = (50.0, 150.0, 300.0, 600.0)
AMPLITUDES = (15.0, 20.0, 40.0, 90.0, 150.0)


def rocking_off(built):
    """The platform's pitch and roll inertia x1000: no rocking, the reduction's regime."""
    pid = built.model.body("platform").id
    built.model.body_inertia[pid][:2] *= 1000.0
    return built


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two frequencies, three amplitudes")
    args = ap.parse_args()
    t0 = time.perf_counter()
    fs = FREQUENCIES[1::2] if args.quick else FREQUENCIES
    amps = AMPLITUDES[::2] if args.quick else AMPLITUDES
    pts = [(f, a) for f in fs for a in amps]
    base = get_preset("nominal")
    exact = np.array([reference.step_per_cycle(base, "x", f, a) for f, a in pts])
    models = {
        "0.2.0 rows, rocking off": rocking_off(old_rows(build_model(
            base.with_numerics(impratio=100.0)))),
        "this model, rocking off": rocking_off(build_model(base)),
        "this model, rocking on": build_model(base),
    }
    dev = {}
    for label, built in models.items():
        steps = measure(built, [DriveSetting.single(Axis.X, f, a) for f, a in pts],
                        nthread=2).step_per_cycle
        dev[label] = steps / exact - 1
    print(f"{'f Hz':>5s} | {'A V':>5s} | {'exact um':>8s} | "
          + " | ".join(f"{k:>24s}" for k in dev))
    for i, (f, a) in enumerate(pts):
        print(f"{f:5.0f} | {a:5.0f} | {exact[i] * 1e6:8.3f} | "
              + " | ".join(f"{d[i]:+24.2%}" for d in dev.values()))
    for k, d in dev.items():
        print(f"{k}: largest |deviation| {np.abs(d).max():.2%}, mean {d.mean():+.2%}")
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
