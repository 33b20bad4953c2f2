"""MuJoCo's stick-slip step against the exact event-driven Coulomb reference (reference.py).

1. step per cycle and back-slip against frequency at 150 V (x axis), at the preset's tube damping
   and at a second damping (``--damping``);
2. step per cycle against amplitude at a fixed frequency (``--amp-frequency``), both dampings;
3. the zero-step amplitude: MuJoCo's (largest amplitude with a step below 2% of the full one),
   the reference's exact one (feet held for good,
   stickslip_mj.validation.reference.zero_step_amplitude)
   and the quasi-static closed form mu M g / (6 k g_v) (== laws.flyback_threshold);
4. the MuJoCo step's timestep convergence at the three drives of
   tests/validation/test_reference.py (the margin of that test's tolerance): the same drives at
   half the timestep.

Prints tables and writes a figure of both step-against-frequency curves (``--out``).

    python benchmarks/reference_check.py [--preset nominal] [--damping 0.5] [--quick]
        [--out docs/reference_check.png] [--nthread 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from matplotlib.figure import Figure

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.figures.plots import save_figure
from stickslip_mj.maps.locomotion import DriveSetting, back_slip, flyback_threshold
from stickslip_mj.maps.measure import Timing, steady_motion
from stickslip_mj.physics.drive import Axis, axis_weights, validate_stepping
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import Preset, get_preset
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.validation import reference, reference_model

FREQUENCIES = (50, 100, 200, 350, 600, 1000, 1400, 2000)
QUICK_FREQUENCIES = (100, 600, 1000, 2000)
AMPLITUDES = (2, 4, 6, 8, 10, 15, 20, 30, 50, 75, 100, 150)
QUICK_AMPLITUDES = (4, 8, 15, 50, 150)
# tests/validation/test_reference.py
TEST_DRIVES = ((100.0, 150.0), (600.0, 150.0), (1000.0, 150.0))
FULL = 150.0
# The timing tests/validation/test_reference.py's MuJoCo tolerances were measured with (30 ms each).
TIMING = Timing(soft_start=0.03, settle=0.03, window=0.03)


@dataclasses.dataclass(frozen=True)
class Row:
    """One drive point: MuJoCo and the reference."""

    frequency: float
    amplitude: float
    mj_step: float
    mj_back: float
    mj_lift: float
    ref: reference.ReferenceResult | None
    ref_wall: float
    note: str = ""

    @property
    def deviation(self) -> float:
        """(MuJoCo - reference) / reference; NaN where the reference does not step."""
        if self.ref is None or self.ref.slip_fraction == 0:
            return float("nan")
        return (self.mj_step - self.ref.step_per_cycle) / self.ref.step_per_cycle


def mid_ramp_start(traj, preset: Preset, t_from: float) -> float:
    """First time after ``t_from`` where the x axis value falls through 0 (mid ramp)."""
    w = axis_weights(preset.robot)[0]
    value = traj.voltage @ w / float(w @ w)
    i0 = int(np.searchsorted(traj.t, t_from))
    down = np.nonzero((value[i0:-1] > 0) & (value[i0 + 1:] <= 0))[0]
    return float(traj.t[i0 + down[0] + 1]) if down.size else t_from


def mujoco_point(built, f: float, a: float) -> tuple[float, float, float]:
    """MuJoCo step per cycle, mean back-slip (cycles from mid ramp) and max lift, one drive."""
    setting = DriveSetting.single(Axis.X, f, a)
    (tr,) = run_open_loop(built, [setting], TIMING.duration, soft_start=TIMING.soft_start,
                          record_every=5)
    res = steady_motion([setting], [tr], TIMING)
    # Cycles from mid ramp (as the reference counts them), at least one whole one in the run.
    t0 = mid_ramp_start(tr, built.preset, max(TIMING.soft_start, TIMING.duration - 2 / f))
    bs = back_slip(tr, Axis.X, f, t0=t0)
    return float(res.step_per_cycle[0]), float(bs.per_cycle.mean()), float(res.max_lift[0])


def point(built, f: float, a: float) -> Row:
    p = built.preset
    try:
        validate_stepping(f, a, rated_voltage=p.robot.tube.rated_voltage, amplifier=p.amplifier)
    except UserError as exc:
        return Row(f, a, np.nan, np.nan, np.nan, None, 0.0, f"skipped: {exc}")
    note = ""
    try:
        mj = mujoco_point(built, f, a)
    except SimulationError as exc:
        mj, note = (np.nan, np.nan, np.nan), f"MuJoCo: {exc}"
    t = time.perf_counter()
    try:
        ref = reference.simulate(p, "x", f, a)
    except SimulationError as exc:
        ref, note = None, f"reference: {exc}"
    return Row(f, a, *mj, ref, time.perf_counter() - t, note)


def print_rows(rows: list[Row], first: str) -> None:
    print(f"{first:>7s} | {'MuJoCo [um]':>11s} | {'ref [um]':>9s} | {'dev':>7s} | "
          f"{'MJ back [um]':>12s} | {'ref back [um]':>13s} | {'MJ lift [um]':>12s} | "
          f"{'ref slip':>8s} | {'cycles':>6s} | {'ref s':>5s}")
    for r in rows:
        key = r.frequency if first.startswith("f") else r.amplitude
        if r.note.startswith("skipped"):
            print(f"{key:7.0f} | {r.note}")
            continue
        ref = r.ref
        flag = " *" if abs(r.deviation) > 0.03 or (ref and ref.slip_fraction == 0
                                                   and abs(r.mj_step) > 0) else ""
        print(f"{key:7.0f} | {r.mj_step * 1e6:11.4f} | "
              f"{(ref.step_per_cycle * 1e6 if ref else np.nan):9.4f} | "
              f"{r.deviation:7.2%} | {r.mj_back * 1e6:12.4f} | "
              f"{(ref.back_slip * 1e6 if ref else np.nan):13.4f} | {r.mj_lift * 1e6:12.4f} | "
              f"{(ref.slip_fraction if ref else np.nan):8.3f} | {(ref.cycles if ref else 0):6d} | "
              f"{r.ref_wall:5.1f}{flag}{('  ' + r.note) if r.note else ''}")


def describe(p: Preset) -> str:
    tube = p.robot.tube
    q = getattr(tube, "quality_factor", None)
    amp = ", ".join(f"{f.name}={getattr(p.amplifier, f.name):g}"
                    for f in dataclasses.fields(p.amplifier))
    num = ", ".join(f"{f.name}={getattr(p.numerics, f.name)}"
                    for f in dataclasses.fields(p.numerics))
    return (f"tube damping {p.robot.tube_damping:.6g} N*s/m per slide joint"
            f"{f' (Q = {q:g})' if q is not None else ''}, stiffness {tube.stiffness:.6g} N/m, "
            f"gain {tube.actuator_gain:.6g} N/V, mu {p.robot.friction:g}\n  amplifier: {amp}\n"
            f"  numerics: {num}")


ROCKING_CHECK = (350.0, 600.0)  # Hz: where the gap exceeds 3% at the preset's damping


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="nominal")
    # 0.5 N s/m: Q_m = 1.26, heavily damped; 1.0 (Q_m 0.63) is below the presets' accepted
    # Q_m >= 1 (physics.params.validate_preset).
    ap.add_argument("--damping", type=float, default=0.5,
                    help="second tube damping, N*s/m per slide joint (default 0.5, Q_m 1.26)")
    ap.add_argument("--amp-frequency", type=float, default=500.0)
    ap.add_argument("--out", default="docs/reference_check.png")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    t_start = time.perf_counter()
    base = get_preset(args.preset)
    presets = {"preset": base, "second": reference_model.with_tube_damping(base, args.damping)}
    freqs = QUICK_FREQUENCIES if args.quick else FREQUENCIES
    amps = QUICK_AMPLITUDES if args.quick else AMPLITUDES
    sweeps = {}
    for label, p in presets.items():
        built = build_model(p)
        print(f"\n=== {label} damping: {describe(p)}")
        print(f"  model timestep {built.model.opt.timestep:g} s; stroke "
              f"{p.robot.stroke * 1e6:.3f} um p-p at 150 V; body-on-legs mode "
              f"{p.robot.body_resonance_hz:.0f} Hz, tip mode {p.robot.tip_resonance_hz:.0f} Hz")
        print(f"\n1. step per cycle against frequency, x, {FULL:g} V (*: |dev| > 3%, or MuJoCo "
              f"steps where the reference's feet never slip; dev nan: no reference step)")
        frows = [point(built, f, FULL) for f in freqs]
        print_rows(frows, "f [Hz]")
        print(f"\n2. step per cycle against amplitude, x, {args.amp_frequency:g} Hz")
        arows = [point(built, args.amp_frequency, a) for a in amps]
        print_rows(arows, "A [V]")
        full = next((r.mj_step for r in arows if r.amplitude == max(amps)), np.nan)
        below = [r.amplitude for r in arows if abs(r.mj_step) < 0.02 * abs(full)]
        zs = reference.zero_step_amplitude(p, args.amp_frequency)
        print(f"\n3. zero-step amplitude at {args.amp_frequency:g} Hz: MuJoCo (largest A with "
              f"step < 2% of full, of those measured) {max(below) if below else 0.0:.1f} V; "
              f"reference, exact (feet held for good) {zs:.3f} V; quasi-static closed form "
              f"mu M g/(6 k g_v) {reference.quasi_static_threshold(p):.3f} V "
              f"(laws.flyback_threshold {flyback_threshold(built):.3f} V)")
        sweeps[label] = (p, frows)

        print("\n4. MuJoCo timestep convergence at the test drives (step at dt and dt/2)")
        half = build_model(p.with_numerics(timestep=p.numerics.timestep / 2))
        for f, a in TEST_DRIVES:
            s1 = next((r.mj_step for r in frows if r.frequency == f), None)
            if s1 is None:
                s1 = mujoco_point(built, f, a)[0]
            s2 = mujoco_point(half, f, a)[0]
            ref = next((r.ref.step_per_cycle for r in frows if r.frequency == f and r.ref),
                       None)
            dev = f"; dev vs reference {(s1 - ref) / ref:+.2%} (dt), {(s2 - ref) / ref:+.2%} " \
                  f"(dt/2)" if ref else ""
            print(f"  {f:6.0f} Hz {a:g} V: {s1 * 1e6:.4f} um (dt), {s2 * 1e6:.4f} um (dt/2), "
                  f"change {(s1 - s2) / s2:+.2%}{dev}")

    print("\n5. attribution: the platform's rocking switched off (pitch and roll inertia x1000), "
          "preset damping")
    built = build_model(base)
    stiff = build_model(base)
    pid = stiff.model.body("platform").id
    stiff.model.body_inertia[pid][:2] *= 1000.0
    for f in ROCKING_CHECK:
        e = reference.step_per_cycle(base, "x", f, FULL)
        s_as, _, lift_as = mujoco_point(built, f, FULL)
        s_off, _, lift_off = mujoco_point(stiff, f, FULL)
        print(f"  {f:6.0f} Hz: reference {e * 1e6:.3f} um; MuJoCo {s_as * 1e6:.3f} um "
              f"({(s_as - e) / e:+.2%}, lift {lift_as * 1e6:.3f} um); rocking off "
              f"{s_off * 1e6:.3f} um ({(s_off - e) / e:+.2%}, lift {lift_off * 1e6:.3f} um)")

    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for (_label, (p, rows)), color in zip(sweeps.items(), ("C0", "C1"), strict=True):
        ok = [r for r in rows if r.ref is not None]
        f = np.array([r.frequency for r in ok])
        c = p.robot.tube_damping
        ax.plot(f, [r.mj_step * 1e6 for r in ok], "o-", color=color,
                label=f"MuJoCo, c = {c:.3g} N s/m")
        ax.plot(f, [r.ref.step_per_cycle * 1e6 for r in ok], "s--", color=color, mfc="none",
                label=f"Coulomb reference, c = {c:.3g} N s/m")
    ax.axhline(base.robot.stroke * 1e6, color="0.5", lw=0.8, ls=":", label="stroke 2 g A")
    ax.set_xlabel("drive frequency [Hz]")
    ax.set_ylabel("step per cycle [um]")
    ax.set_title(f"x drive, {FULL:g} V, preset {base.name}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    print(f"\nfigure: {save_figure(fig, args.out)}")
    print(f"total wall time {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main()
