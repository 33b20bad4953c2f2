"""The stick-slip laws of the physics model, printed as tables.

1. velocity against frequency at 150 V (linear fit and R^2 over the drive band, roll-off above);
2. step per cycle against amplitude at 500 Hz and the zero-step threshold (with the closed form);
3. back-slip during the flybacks;
4. top speed at the top of the drive band;
5. favoured axes against mixed channels (relative error of superposition);
6. drift at standstill with the tubes held deflected.

    python benchmarks/locomotion.py [--preset nominal|as-built]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip_mj.maps.locomotion import (
    LinearFit,
    amplitude_sweep,
    back_slip,
    flyback_threshold,
    frequency_sweep,
    standstill_drift,
)
from stickslip_mj.maps.measure import measure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop

BAND = (100, 200, 400, 600, 800, 1000, 1200, 1400)
ROLLOFF = (1600, 2000, 2400)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="nominal")
    args = ap.parse_args()
    t0 = time.perf_counter()
    built = build_model(args.preset)
    r = built.preset.robot
    print(f"preset {args.preset}: stroke {r.stroke * 1e6:.2f} um p-p at 150 V, tip resonance "
          f"{r.tip_resonance_hz:.0f} Hz, body-on-legs mode {r.body_resonance_hz:.0f} Hz")

    print("\n1. velocity against frequency, 150 V")
    print(f"{'axis':>6s} | {'f [Hz]':>7s} | {'v [mm/s or rad/s]':>18s} | "
          f"{'step [um or mrad]':>18s}")
    for axis in (Axis.X, Axis.Y, Axis.THETA):
        sw = frequency_sweep(built, axis, BAND + ROLLOFF, 150.0, nthread=2)
        k = 1.0 if axis is Axis.THETA else 1e3
        for f, v, s in zip(sw.frequency, sw.velocity, sw.step, strict=True):
            print(f"{axis.value:>6s} | {f:7.0f} | {v * k:18.4f} | {s * 1e3 * k:18.4f}")
        band = sw.frequency <= BAND[-1]
        fit = LinearFit.of(sw.frequency[band], sw.velocity[band])
        print(f"{axis.value:>6s}   band {BAND[0]}-{BAND[-1]} Hz: slope {fit.slope * k * 1e3:.4f} "
              f"(um or mrad per cycle), R^2 = {fit.r2:.5f}; top of band "
              f"{sw.velocity[band][-1] * k:.3f}, "
              f"best in roll-off {sw.velocity[~band].max() * k:.3f}")

    print("\n2. step per cycle against amplitude, x at 500 Hz")
    amps = (1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50, 75, 100, 125, 150)
    asw = amplitude_sweep(built, Axis.X, amps, 500.0, nthread=2)
    full = asw.step[-1]
    print(f"{'A [V]':>6s} | {'step [um]':>10s} | {'share of full':>13s}")
    for a, s in zip(asw.amplitude, asw.step, strict=True):
        print(f"{a:6.1f} | {s * 1e6:10.4f} | {s / full:13.2%}")
    print(f"zero-step threshold (largest A with step < 2% of full): {asw.threshold:.1f} V; "
          f"closed-form bound mu*N/(2*k*g) = {flyback_threshold(built):.2f} V")
    mono = np.all(np.diff(asw.step[asw.amplitude > asw.threshold]) > 0)
    print(f"monotone above the threshold: {bool(mono)}")

    print("\n3. back-slip during the flybacks (x, 150 V)")
    print(f"{'f [Hz]':>7s} | {'mean back-slip [um]':>19s} | {'net step [um]':>13s} | {'ratio':>6s}")
    for f in (5, 10, 20, 50, 200, 1000):
        (tr,) = run_open_loop(built, {Axis.X: AxisCommand.stepping(f, 150.0, 1)},
                              0.03 + 3.0 / f, soft_start=0.03, record_every=1)
        bs = back_slip(tr, Axis.X, f, t0=0.03 + 1.0 / f)
        print(f"{f:7d} | {bs.per_cycle.mean() * 1e6:19.4f} | {bs.step * 1e6:13.4f} | "
              f"{bs.per_cycle.mean() / bs.step:6.2%}")

    print("\n5. favoured axes against mixed channels (150 V)")
    settings = {
        "x 1200": {Axis.X: AxisCommand.stepping(1200, 150, 1)},
        "y 840": {Axis.Y: AxisCommand.stepping(840, 150, 1)},
        "theta 600": {Axis.THETA: AxisCommand.stepping(600, 150, 1)},
        "x 1200 + y 840": {Axis.X: AxisCommand.stepping(1200, 150, 1),
                           Axis.Y: AxisCommand.stepping(840, 150, 1)},
        "x 1200 + theta 600": {Axis.X: AxisCommand.stepping(1200, 150, 1),
                               Axis.THETA: AxisCommand.stepping(600, 150, 1)},
    }
    res = measure(built, list(settings.values()), nthread=2).velocity
    single = {k: v for k, v in zip(settings, res, strict=True) if "+" not in k}
    lever = r.leg_radius  # theta errors scaled to foot arc length for a common norm
    scale = np.array([1.0, 1.0, lever])
    print(f"{'drive':>20s} | {'ux mm/s':>8s} | {'uy mm/s':>8s} | {'w rad/s':>8s} | "
          f"{'|e|/|u| vs sum of singles':>25s}")
    for k, v in zip(settings, res, strict=True):
        if "+" in k:
            parts = [p.strip() for p in k.split("+")]
            expect = sum(single[p] for p in parts)
        else:
            axis = {"x": 0, "y": 1, "theta": 2}[k.split()[0]]
            expect = np.zeros(3)
            expect[axis] = v[axis]
        rel = np.linalg.norm((v - expect) * scale) / np.linalg.norm(expect * scale)
        print(f"{k:>20s} | {v[0] * 1e3:8.3f} | {v[1] * 1e3:8.3f} | {v[2]:8.4f} | {rel:25.2%}")

    print("\n6. standstill drift over 1 s, tubes held at +-100 V (x and theta mixed)")
    volts = np.array([100.0, -60.0, -40.0, 100.0, 80.0, 30.0])
    dr = standstill_drift(built, volts, duration=1.0, nthread=1)
    step = 22.9e-6
    print(f"drift {dr.displacement * 1e9:.3f} nm and {dr.rotation * 1e6:.3f} urad over "
          f"{dr.duration:.2f} s = {dr.displacement / step:.3%} of one 22.9 um step")
    print(f"\ntotal wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
