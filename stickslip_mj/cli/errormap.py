"""``stickslip errormap``: measure e(u) over a plane of requests; write the map and Figs 2, 4."""

from __future__ import annotations

import argparse

from stickslip_mj.cli import _args, _cost, _sweep
from stickslip_mj.core.outputs import json_text, output_set
from stickslip_mj.core.progress import Progress
from stickslip_mj.figures.errormap import plot_axis_errors, plot_error_contours, save_figure
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_errormap, plane_requests
from stickslip_mj.maps.errormap_result import PLANES
from stickslip_mj.maps.strategies import BEST_DRIVE, DRIVES
from stickslip_mj.maps.tasks import swept_measure
from stickslip_mj.physics.drive import Axis
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import DEFAULT_PRESET, PRESET_NAMES


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``errormap`` subcommand."""
    p = sub.add_parser("errormap", help="measure the velocity-error map e(u)",
                       description="Request an N x N grid of body velocities over a plane "
                                   "through the inverse map, measure what the physics performs, "
                                   "and write DIR/errormap.npz, the |e| contours (Fig. 2) and "
                                   "the errors along x (Fig. 4); prints u_max and c of (3)-(4).")
    p.add_argument("--plane", required=True, choices=list(PLANES))
    p.add_argument("--grid", required=True, type=int, metavar="N")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=PRESET_NAMES)
    p.add_argument("--map", metavar="FILE.npz", help="inverse map (default the shipped one)")
    p.add_argument("--span", type=float, nargs=2, metavar=("UA", "UB"),
                   help="half-widths of the plane, SI (m/s or rad/s); default the calibrated "
                        "limits")
    _args.add_constraint_options(p)
    p.add_argument("--drive", default=BEST_DRIVE, choices=list(DRIVES),
                   help=f"how mixed requests share the channels: superposed per-axis sawtooths "
                        f"clipped at the rail, per-axis amplitudes kept within the rail "
                        f"(budget), or one common sawtooth (vector); docs/drive_strategies.md "
                        f"(default {BEST_DRIVE}, the most accurate as measured)")
    p.add_argument("--out", metavar="DIR", help="output folder (default errormap_<plane>)")
    p.add_argument("--nthread", type=int, default=0, help="worker threads (0: all cores)")
    _sweep.add_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Measure, save and print; every argument and the output folder are checked first."""
    _args.integer("--grid", args.grid, low=2, high=_args.MAX_ERRORMAP_GRID)
    _args.constraint_options(args)
    _args.threads("--nthread", args.nthread)
    out = _args.output_dir("--out", args.out if args.out is not None
                           else f"errormap_{args.plane}")
    sched = _sweep.scheduler(args)
    built = build_model(args.preset)
    inv = InverseMap.load(args.map, built) if args.map is not None else \
        InverseMap.for_model(built)
    span = tuple(args.span) if args.span else None
    plane_requests(inv, args.plane, args.grid, span)  # refuse bad spans before any work
    runs = args.grid ** 2 + _cost.axis_runs(args.axis_points)
    what = f"errormap --grid {args.grid} --axis-points {args.axis_points} ({runs} runs)"
    estimate = _cost.guard(what, _cost.simulated_seconds(runs), _cost.cores(sched, runs),
                           allow_long=args.allow_long, fix="lower --grid or --axis-points",
                           quiet=args.json)
    with _sweep.sweeper(sched) as sweeper, \
            Progress(f"errormap {args.plane}", enabled=not args.json) as progress:
        _cost.say(estimate)
        measurer = swept_measure(sweeper, resume=_sweep.resume_dir(args),
                                 settings=dict(preset=args.preset, plane=args.plane,
                                               grid=args.grid, span=span,
                                               axis_points=args.axis_points, drive=args.drive))
        res = measure_errormap(built, inv, args.plane, args.grid, span=span,
                               axis_points=args.axis_points, margin=args.margin,
                               nthread=args.nthread, progress=progress, measurer=measurer,
                               drive=args.drive)
    con = res.constraint.as_dict()
    with output_set(out) as stage:
        path = res.save(stage / "errormap.npz")
        fig2 = plot_error_contours(res)["ax"].figure
        fig4 = plot_axis_errors(res, axis=Axis.X)["ax"].figure
        f2 = save_figure(fig2, stage / "fig2_error_contours.png")
        f4 = save_figure(fig4, stage / "fig4_error_x.png")
        path, f2, f4 = (out / p.name for p in (path, f2, f4))
        text = json_text(dict(con, plane=args.plane, grid=args.grid, preset=args.preset,
                              drive=args.drive, errormap=str(path), figures=[str(f2), str(f4)]))
    if args.json:
        print(text)
        return 0
    print(f"preset {args.preset}: {args.grid} x {args.grid} error map over {args.plane} "
          f"({args.drive} drive) written to {path}")
    print(f"  figures {f2}, {f4}")
    names = ("x", "y", "theta")
    for j, name in enumerate(names):
        if not con["exists"][j]:
            print(f"  {name}: no u_max satisfies (3)-(4) at the measured speeds")
            continue
        unit = "rad/s" if name == "theta" else "m/s"
        cs = ", ".join(f"c_{names[i]}{name} = {con['c'][i][j]:.3g}" for i in range(3))
        tot = sum(con["c_scaled"][i][j] for i in range(3))
        print(f"  {name}: u_max = {con['u_max'][j]:.4g} {unit}; {cs} (SI); "
              f"sum of scaled c = {tot:.3f}")
    return 0
