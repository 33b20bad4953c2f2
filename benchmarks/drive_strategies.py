"""Drive strategies compared: error maps per plane and strategy, and where mixed errors come from.

For each plane (xy, x-theta, y-theta) the as-built robot's error map is measured on an N x N grid
under each drive strategy (superpose, budget, vector; stickslip_mj/maps/strategies.py), and once
more under superpose with the amplifier's rail lifted to 3x the rated voltage (analysis only: the
superposed sum is then never clipped; the tube, its gain and the contact are unchanged, the DAC
step grows 3x, 14 mV). The mixed requests (both plane components non-zero) give the table:

* superpose: the error as shipped;
* rail lifted: the same drive without clipping; the difference to superpose is the clipping;
* axes alone: the vector sum of the errors the two components make on their own (the grid's own
  axis rows); what the unclipped drive errs beyond it is contact interference (one axis's
  flybacks breaking the other's stick phase, friction-cone coupling);
* budget and vector: the two drives that never clip.

The single-axis points under the lifted rail against the shipped rail (they never clip) give the
attribution's floor: what the lifted rail changes where it should change nothing.

    python benchmarks/drive_strategies.py [--grid 9] [--planes xy x-theta y-theta] [--out DIR]
    python benchmarks/drive_strategies.py --amplitude-law      # the budget's amplitude law

Writes DIR/errormap_<plane>_<drive>.npz, DIR/lifted_<plane>.npz and docs/fig2_strategies.png.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from stickslip_mj.figures.errormap import plot_strategies, save_figure
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_errormap, measure_requests, plane_requests
from stickslip_mj.maps.errormap_result import PLANES, ErrorMapResult
from stickslip_mj.maps.locomotion import DriveSetting
from stickslip_mj.maps.measure import measure
from stickslip_mj.maps.strategies import DRIVES, AmplitudeLaw, channel_peak, planner
from stickslip_mj.physics.drive import AXIS_ORDER, Drive
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import override

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIFT = 3.0


def amplitude_law(nthread: int) -> None:
    """Print the measured step share against amplitude and the law's prediction."""
    built = build_model("as-built")
    amps, fs = (40.0, 75.0, 110.0, 150.0), (300.0, 900.0)
    sets = [DriveSetting.single(a, f, v) for a in AXIS_ORDER for f in fs for v in amps]
    step = measure(built, sets, nthread=nthread).step_per_cycle.reshape(3, len(fs), len(amps))
    law, rated = AmplitudeLaw(), built.preset.robot.tube.rated_voltage
    print("| axis | f (Hz) | " + " | ".join(f"{v:g} V" for v in amps) + " |")
    print("|---|---|" + "---|" * len(amps))
    for i, a in enumerate(AXIS_ORDER):
        for k, f in enumerate(fs):
            share = step[i, k] / step[i, k, -1]
            print(f"| {a.value} | {f:g} | " + " | ".join(f"{s:.3f}" for s in share) + " |")
    print("| law h(A) | | " + " | ".join(f"{law.share(v, rated):.3f}" for v in amps) + " |")


def relative(err: np.ndarray, req: np.ndarray, plane: str, L: float) -> np.ndarray:
    """|e| / |u| in the plane of the request, theta as the foot speed at L, (n,)."""
    idx = [AXIS_ORDER.index(a) for a in PLANES[plane]]
    sc = np.array([1.0, 1.0, L])[idx]
    with np.errstate(divide="ignore", invalid="ignore"):  # u = 0 (not in any table row)
        return (np.linalg.norm(err[..., idx] * sc, axis=-1)
                / np.linalg.norm(req[..., idx] * sc, axis=-1))


def clipped_share(built, inv, req: np.ndarray, drive: str, duration: float) -> float:
    """Share of channel samples the rail clips, over the requests' generated waveforms."""
    robot, amp = built.preset.robot, built.preset.amplifier
    plan = planner(inv, robot, drive)
    dt = built.model.opt.timestep
    n = int(round(duration / dt))
    clipped = total = 0
    lifted = override(built.preset, f"robot.tube.rated_voltage={LIFT * robot.tube.rated_voltage}")
    for u in req:
        cmds = plan.commands(u)
        if channel_peak(cmds, robot) <= robot.tube.rated_voltage:
            total += 6 * n
            continue
        v = Drive(lifted.robot, amp).generate(cmds, n, dt)
        clipped += int(np.count_nonzero(np.abs(v) > robot.tube.rated_voltage))
        total += v.size
    return clipped / total


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=9)
    ap.add_argument("--planes", nargs="+", default=list(PLANES), choices=list(PLANES))
    ap.add_argument("--out", default="drive_strategies_out")
    ap.add_argument("--nthread", type=int, default=0)
    ap.add_argument("--figure", default=str(ROOT / "docs" / "fig2_strategies.png"))
    ap.add_argument("--amplitude-law", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="read the maps from --out if there")
    args = ap.parse_args(argv)
    if args.amplitude_law:
        amplitude_law(args.nthread)
        return 0
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    built = build_model("as-built")
    inv = InverseMap.for_model(built)
    rated = built.preset.robot.tube.rated_voltage
    lifted = build_model(override(built.preset, f"robot.tube.rated_voltage={LIFT * rated}"))
    inv_lifted = InverseMap.for_model(lifted)
    L = built.preset.robot.leg_radius
    rows, table = [], []
    for plane in args.planes:
        row = []
        for drive in DRIVES:
            path = out / f"errormap_{plane}_{drive}.npz"
            t0 = time.perf_counter()
            if args.reuse and path.is_file():
                res = ErrorMapResult.load(path, built=built)
            else:
                res = measure_errormap(built, inv, plane, args.grid, axis_points=2,
                                       nthread=args.nthread, drive=drive)
                res.save(path)
            print(f"{plane} {drive}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
            row.append(res)
        rows.append(row)
        _, _, req = plane_requests(inv, plane, args.grid)
        lpath = out / f"lifted_{plane}.npz"
        if args.reuse and lpath.is_file():
            perf_l = np.load(lpath)["performed"]
        else:
            perf_l = measure_requests(lifted, inv_lifted, req.reshape(-1, 3),
                                      nthread=args.nthread).velocity.reshape(req.shape)
            np.savez(lpath, performed=perf_l)
        ia, ib = (AXIS_ORDER.index(a) for a in PLANES[plane])
        mixed = (req[..., ia] != 0) & (req[..., ib] != 0)
        single = (req[..., ia] != 0) ^ (req[..., ib] != 0)
        n = args.grid
        zero = n // 2  # the grid's axis rows (odd n: the middle row and column are u = 0)
        e_alone = row[0].error[:, zero:zero + 1] + row[0].error[zero:zero + 1, :]
        rel = {d: relative(r.error, req, plane, L) for d, r in zip(DRIVES, row, strict=True)}
        rel["lifted"] = relative(perf_l - req, req, plane, L)
        rel["alone"] = relative(e_alone, req, plane, L)
        floor = np.abs(rel["lifted"][single] - rel["superpose"][single])
        share = clipped_share(built, inv, req[mixed], "superpose",
                              inv.calibration.timing.duration)
        table.append((plane, {k: v[mixed] for k, v in rel.items()}, floor, share,
                      {k: v[single] for k, v in rel.items()}))
    print(f"\nas-built, {args.grid} x {args.grid} grid over +-u_limits, relative in-plane error "
          f"|e|/|u| (theta at L = {L * 1e3:g} mm), mean (max) over the mixed requests:\n")
    print("| plane | superpose | rail lifted | axes alone | clipping | contact interference "
          "| budget | vector | favoured axes (superpose) | floor | clipped samples |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for plane, r, floor, share, single in table:
        def cell(k, r=r):
            return f"{100 * r[k].mean():.1f}% ({100 * r[k].max():.0f}%)"
        clip = r["superpose"].mean() - r["lifted"].mean()
        inter = r["lifted"].mean() - r["alone"].mean()
        print(f"| {plane} | {cell('superpose')} | {cell('lifted')} | {cell('alone')} | "
              f"{100 * clip:+.1f} pts | {100 * inter:+.1f} pts | {cell('budget')} | "
              f"{cell('vector')} | {100 * single['superpose'].mean():.1f}% | "
              f"{100 * floor.mean():.1f} pts | {100 * share:.1f}% |")
    fig = plot_strategies(rows)["fig"]
    print(f"\nwrote {save_figure(fig, args.figure)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
