"""The tube tip through a flyback: ringing with a slew-limited flyback, and with the shaped one.

The nominal robot steps along x at 600 Hz, 150 V. With the amplifier's slew alone (3 V/us, a
100 us flyback, half a tip period) the flyback leaves the tip ringing at its 4.9 kHz bending
mode, lightly damped (Q_m 75) and braked only by the sliding friction of the foot. With the
shaped flyback (stretched to one tip period, 205 us, `Amplifier.min_flyback`) the ramp's
residual vibration of an undamped mode vanishes. Prints the ringing amplitude after the flyback
and the step per cycle of both over the drive band; writes docs/flyback_ringing.png.

    python benchmarks/flyback.py [--out docs/flyback_ringing.png]
"""

from __future__ import annotations

import argparse
import dataclasses

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stickslip_mj.figures.plots import save_figure  # noqa: E402
from stickslip_mj.maps.locomotion import DriveSetting  # noqa: E402
from stickslip_mj.maps.measure import measure  # noqa: E402
from stickslip_mj.physics.drive import Axis, AxisCommand  # noqa: E402
from stickslip_mj.physics.model import build_model  # noqa: E402
from stickslip_mj.physics.params import get_preset  # noqa: E402
from stickslip_mj.physics.sim import run_open_loop  # noqa: E402

F = 600.0
STEPS = (200.0, 400.0, 600.0, 800.0, 1000.0, 1200.0)
T0 = 0.06  # s: after the soft start and settling


def run(min_flyback: float | None):
    p = get_preset("nominal")
    if min_flyback is not None:
        p = p.replace(amplifier=dataclasses.replace(p.amplifier, min_flyback=min_flyback))
    built = build_model(p)
    (tr,) = run_open_loop(built, {Axis.X: AxisCommand.stepping(F, 150.0, 1)}, T0 + 3 / F,
                          soft_start=0.03, record_every=1)
    # Leg 0 sits on +y: its tangential axis is -x, so its x deflection is -tangential.
    w = tr.window(T0, None)
    tip_x = -w.leg_deflection[:, 1]
    body_x = w.pose[:, 0] - w.pose[0, 0]
    return p, w.t - w.t[0], tip_x, body_x, w.voltage[:, 1]


def ringing(t: np.ndarray, tip: np.ndarray, volts: np.ndarray) -> float:
    """Peak-to-peak tip motion in the 0.3 ms after the first flyback ends, beyond the ramp's."""
    dv = np.diff(volts)
    fly_end = int(np.flatnonzero(np.abs(dv) > 5 * np.median(np.abs(dv)))[-1]) + 1
    seg = slice(fly_end, fly_end + int(0.3e-3 / (t[1] - t[0])))
    x = t[seg]
    fit = np.polyval(np.polyfit(x, tip[seg], 1), x)
    return float(np.ptp(tip[seg] - fit))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/flyback_ringing.png")
    args = ap.parse_args()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    print(f"{'flyback':>34s} | {'duration us':>11s} | {'ringing um p-p':>14s} | "
          f"{'step um/cycle':>13s}")
    for label, mf in (("slew-limited (3 V/us)", 0.0), ("shaped (one tip period)", None)):
        p, t, tip, body, volts = run(mf)
        dur = max(300.0 / p.amplifier.slew_rate, p.amplifier.min_flyback)
        step = (body[-1] - body[0]) / (t[-1] * F)
        print(f"{label:>34s} | {dur * 1e6:11.0f} | {ringing(t, tip, volts) * 1e6:14.3f} | "
              f"{step * 1e6:13.3f}")
        axes[0].plot(t * 1e3, tip * 1e6, lw=0.9, label=label)
        axes[1].plot(t * 1e3, body * 1e6, lw=0.9, label=label)
    print(f"\n{'flyback':>34s} | " + " | ".join(f"{f:6.0f} Hz" for f in STEPS) +
          "   (step per cycle, um, x, 150 V; largest lift, um)")
    for label, mf in (("slew-limited (3 V/us)", 0.0), ("shaped (one tip period)", None)):
        p = get_preset("nominal")
        if mf is not None:
            p = p.replace(amplifier=dataclasses.replace(p.amplifier, min_flyback=mf))
        res = measure(build_model(p), [DriveSetting.single(Axis.X, f, 150.0) for f in STEPS],
                      nthread=2)
        print(f"{label:>34s} | " + " | ".join(f"{s * 1e6:9.3f}" for s in res.step_per_cycle)
              + f"   lift {res.max_lift.max() * 1e6:.3f}")
    axes[0].set_ylabel("tip deflection along x [um]")
    axes[1].set_ylabel("body x [um]")
    axes[1].set_xlabel("time [ms]")
    axes[0].set_title("x, 600 Hz, 150 V, nominal robot: three cycles")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    print(f"wrote {save_figure(fig, args.out)}")


if __name__ == "__main__":
    main()
