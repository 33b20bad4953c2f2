"""MuJoCo against Drake (a second engine) and the exact Coulomb reference, on the nominal robot.

Needs the ``[validate]`` extra (``pip install -e '.[validate]'``). Prints, in order:

1. Drake's convergence study: its timestep halved (8, 4, 2, 1 us), its friction regularisation
   (stiction tolerance 1e-5, 1e-6, 1e-7 m/s) and its contact approximation, at the regular drive
   points (x 350 Hz 90 V, x 150 Hz 40 V, theta 600 Hz 150 V), at x 50 Hz 15 V (where the
   engines differ most below the rocking regime) and one in the rocking regime (x 1 kHz 150 V,
   reported, not held to the rule).
2. The drive points: frequency sweeps of x and theta at 150 V (50-1400 Hz) and points at 15-90 V:
   MuJoCo's step, Drake's, the exact reference's, Drake against MuJoCo, the foot lift on both
   and whether each rocks (``stickslip_mj.validation.cross_engine``), and the rocking onset on
   both.
3. A 5 x 5 xy error map on both engines through the shipped nominal inverse map: the mean
   |e| / |u| of the mixed and of the favoured requests.
4. The attribution of every step difference > 3% below the rocking regime and of the onsets: the
   same points with the rocking switched off on both engines (pitch and roll inertia x1000, as
   benchmarks/coulomb_deficit.py does) and with Drake's linear (Kelvin-Voigt) dissipation
   instead of Hunt-Crossley.

Draws docs/cross_engine.png.

    python benchmarks/cross_engine.py [--quick] [--figure-only] [--figure docs/cross_engine.png]

``--figure-only`` measures only what the figure shows (parts 2 and 3, without the convergence
study and the attribution).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from coulomb_deficit import rocking_off

from stickslip_mj.figures.cross_engine import cross_engine_figure
from stickslip_mj.figures.plots import save_figure
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_requests, plane_requests
from stickslip_mj.physics.drive import Axis
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation import cross_engine as ce
from stickslip_mj.validation import drake_model as dm

X, TH = Axis.X, Axis.THETA
CONVERGENCE = (ce.DrivePoint(X, 350, 90), ce.DrivePoint(X, 150, 40), ce.DrivePoint(TH, 600, 150),
               ce.DrivePoint(X, 50, 15), ce.DrivePoint(X, 1000, 150))
REGULAR = 3  # the first three are held to the rule (< 0.5% per halving)
SWEEP_F = (50, 100, 200, 350, 500, 600, 700, 800, 1000, 1200, 1400)
LOW = (ce.DrivePoint(X, 50, 15), ce.DrivePoint(X, 150, 20), ce.DrivePoint(X, 300, 40),
       ce.DrivePoint(X, 600, 90), ce.DrivePoint(X, 350, 90), ce.DrivePoint(TH, 300, 40),
       ce.DrivePoint(TH, 600, 15))
LEVER = 10e-3  # the leg radius: rotation as the arc the feet travel


def scale(p: ce.DrivePoint) -> tuple[float, str]:
    return (1e3, "mrad") if p.axis is TH else (1e6, "um")


def convergence(preset, quick: bool) -> None:
    print("1. Drake's convergence (step per cycle; regular points held to < 0.5% per halving)")
    pts = CONVERGENCE[:REGULAR] if quick else CONVERGENCE
    settings = [("dt 8 us", dict(timestep=8e-6)), ("dt 4 us", dict(timestep=4e-6)),
                ("dt 2 us (default)", {}), ("dt 1 us", dict(timestep=1e-6)),
                ("2 us, stiction 1e-5", dict(stiction_tolerance=1e-5)),
                ("2 us, stiction 1e-7", dict(stiction_tolerance=1e-7)),
                ("2 us, similar", dict(approximation="similar")),
                ("2 us, sap (linear damping)", dict(approximation="sap"))]
    if quick:
        settings = settings[1:4]
    print(f"{'setting':>28s} | " + " | ".join(f"{p.label:>18s}" for p in pts)
          + " | s per run")
    prev = None
    for label, kw in settings:
        robot = dm.build(preset, dm.DrakeNumerics(**kw))
        t = time.perf_counter()
        res = ce.measure_drake(robot, pts)
        wall = (time.perf_counter() - t) / len(pts)
        steps = np.array([r.step_per_cycle for r in res])
        cells = []
        for i, (p, s) in enumerate(zip(pts, steps, strict=True)):
            k, _ = scale(p)
            dev = "" if prev is None or not label.startswith("dt") else \
                f" ({s / prev[i] - 1:+.2%})"
            cells.append(f"{s * k:8.4f}{dev:>10s}")
        if label.startswith("dt"):
            prev = steps
        print(f"{label:>28s} | " + " | ".join(f"{c:>18s}" for c in cells) + f" | {wall:6.1f}")


def table(rows: list[tuple[ce.PointResult, ce.PointResult, float]]) -> None:
    print(f"{'drive point':>22s} | {'MuJoCo':>9s} | {'Drake':>9s} | {'exact':>9s} | "
          f"{'Dr/MJ':>7s} | {'MJ/exact':>8s} | {'lift MJ um':>10s} | {'lift Dr um':>10s} | "
          f"{'rocks MJ':>8s} | {'rocks Dr':>8s}")
    for m, d, ref in rows:
        k, unit = scale(m.point)
        refc = f"{ref * k:9.4f}" if np.isfinite(ref) else f"{'-':>9s}"
        mref = f"{m.step_per_cycle / ref - 1:+8.2%}" if np.isfinite(ref) else f"{'-':>8s}"
        print(f"{m.point.label:>22s} | {m.step_per_cycle * k:9.4f} | {d.step_per_cycle * k:9.4f}"
              f" | {refc} | {d.step_per_cycle / m.step_per_cycle - 1:+7.2%} | {mref} | "
              f"{m.foot_lift * 1e6:+10.3f} | {d.foot_lift * 1e6:+10.3f} | "
              f"{'yes' if m.rocks else 'no':>8s} | {'yes' if d.rocks else 'no':>8s}   [{unit}]")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points, no map")
    ap.add_argument("--figure", default="docs/cross_engine.png")
    ap.add_argument("--nthread", type=int, default=2)
    ap.add_argument("--figure-only", action="store_true",
                    help="only the sweeps and the map the figure draws")
    args = ap.parse_args()
    t0 = time.perf_counter()
    preset = get_preset("nominal")
    built, robot = build_model(preset), dm.build(preset)
    print(f"nominal robot; Drake {dm.drake_version()}, {dm.DrakeNumerics()}")
    print(f"rocking threshold (a foot's static compression W / k_n): "
          f"{ce.rest_compression(preset) * 1e6:.4f} um\n")
    if not args.figure_only:
        convergence(preset, args.quick)
        print(f"({time.perf_counter() - t0:.0f} s)\n")

    freqs = SWEEP_F[::3] if args.quick else SWEEP_F
    sweeps = {}
    for axis in (X, TH):
        pts = [ce.DrivePoint(axis, f, 150) for f in freqs]
        sweeps[f"{axis.value}, 150 V"] = ce.compare(built, robot, pts, nthread=args.nthread)
    low = ce.compare(built, robot, LOW[:3] if args.quick else LOW, nthread=args.nthread)
    print("2. drive points (step per cycle; lift: the largest foot clearance in the window; "
          "rocks: lift > W / k_n)")
    rows = [(m, d, r) for c in (*sweeps.values(), low)
            for m, d, r in zip(c.mujoco, c.drake, c.reference, strict=True)]
    table(rows)
    for label, c in sweeps.items():
        fm, sm = ce.onset(c.mujoco)
        fd, sd = ce.onset(c.drake)
        print(f"rocking onset, {label}: first MuJoCo {fm:g} Hz, Drake {fd:g} Hz; sustained "
              f"MuJoCo {sm:g} Hz, Drake {sd:g} Hz")
    regular = [(m, d) for m, d, _ in rows if not (m.rocks or d.rocks)]
    dev = np.array([d.step_per_cycle / m.step_per_cycle - 1 for m, d in regular])
    print(f"below the rocking regime ({len(regular)} points): largest |Drake/MuJoCo - 1| "
          f"{np.abs(dev).max():.2%}, mean {dev.mean():+.2%}")
    print(f"({time.perf_counter() - t0:.0f} s)\n")

    contrast = None
    if not args.quick:
        print("3. 5 x 5 xy error map (nominal, shipped inverse map, superposed drive)")
        inv = InverseMap.for_model(built)
        _, _, req = plane_requests(inv, "xy", 5)
        flat = req.reshape(-1, 3)
        t = time.perf_counter()
        perf_m = measure_requests(built, inv, flat, nthread=args.nthread).velocity
        tm = time.perf_counter() - t
        t = time.perf_counter()
        perf_d = measure_requests(built, inv, flat, measurer=ce.drake_measurer(robot)).velocity
        td = time.perf_counter() - t
        contrast = {"mujoco": ce.map_contrast("mujoco", flat, perf_m, LEVER),
                    "drake": ce.map_contrast("drake", flat, perf_d, LEVER)}
        for name, c in contrast.items():
            print(f"{name:>7s}: favoured mean |e|/|u| {c.favoured_mean:6.1%}, mixed "
                  f"{c.mixed_mean:6.1%}, mixed > favoured: {c.mixed_mean > c.favoured_mean}")
        rel_m, rel_d = contrast["mujoco"].relative, contrast["drake"].relative
        ok = np.isfinite(rel_m)
        print(f"per request |e|/|u|, Drake - MuJoCo: mean {np.mean(rel_d[ok] - rel_m[ok]):+.1%}, "
              f"largest |.| {np.abs(rel_d[ok] - rel_m[ok]).max():.1%}; wall MuJoCo {tm:.0f} s "
              f"({args.nthread} threads), Drake {td:.0f} s (one core)")
        print(f"({time.perf_counter() - t0:.0f} s)\n")

    print("4. attribution: rocking off on both engines (pitch and roll inertia x1000); Drake "
          "with linear (Kelvin-Voigt) dissipation")
    big = [m.point for m, d, _ in rows
           if abs(d.step_per_cycle / m.step_per_cycle - 1) > 0.03]
    onset_pts = [ce.DrivePoint(X, f, 150) for f in (600, 800)]
    pts = list(dict.fromkeys([*big, *onset_pts]))
    if pts and not args.figure_only:
        off = ce.compare(rocking_off(build_model(preset)), dm.build(preset, dm.DrakeNumerics(
            pitch_roll_inertia_scale=1000.0)), pts, nthread=args.nthread)
        sap = ce.measure_drake(dm.build(preset, dm.DrakeNumerics(approximation="sap")), pts)
        base = {m.point: (m, d) for m, d, _ in rows}
        print(f"{'drive point':>22s} | {'Dr/MJ':>7s} | {'rocking off: Dr/MJ':>18s} | "
              f"{'lift off MJ/Dr um':>17s} | {'MJ/exact off':>12s} | {'Dr sap/MJ':>9s} | "
              f"{'lift sap um':>11s}")
        for i, p in enumerate(pts):
            m, d = base.get(p) or (None, None)
            dd = f"{d.step_per_cycle / m.step_per_cycle - 1:+7.2%}" if m else f"{'-':>7s}"
            mo, do, ref = off.mujoco[i], off.drake[i], off.reference[i]
            mref = f"{mo.step_per_cycle / ref - 1:+12.2%}" if np.isfinite(ref) else \
                f"{'-':>12s}"
            sp = sap[i].step_per_cycle / m.step_per_cycle - 1 if m else np.nan
            print(f"{p.label:>22s} | {dd} | {do.step_per_cycle / mo.step_per_cycle - 1:+18.2%}"
                  f" | {mo.foot_lift * 1e6:+8.3f}/{do.foot_lift * 1e6:+8.3f} | {mref} | "
                  f"{sp:+9.2%} | {sap[i].foot_lift * 1e6:+11.3f}")
    fig = cross_engine_figure(sweeps, contrast)
    save_figure(fig, args.figure)
    print(f"\nwrote {args.figure}; total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
