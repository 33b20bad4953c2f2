"""``stickslip calibrate``: the inverse drive map (six half-directions) or the whole-space map."""

from __future__ import annotations

import argparse

from stickslip_mj.cli import _args, _cost, _sweep
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.outputs import json_text, writing
from stickslip_mj.core.progress import Progress
from stickslip_mj.maps.calibration import DEFAULT_GRID, HALF_DIRECTIONS, InverseMap, calibrate
from stickslip_mj.maps.strategies import DRIVES
from stickslip_mj.maps.tasks import swept_measure
from stickslip_mj.maps.whole_space import DEFAULT_DRIVE as WHOLE_DRIVE
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import DEFAULT_PRESET, PRESET_NAMES

SPACES = ("axes", "whole")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser("calibrate", help="calibrate the inverse drive map",
                       description="Drive the physics along +x, -x, +y, -y, +theta, -theta over "
                                   "a grid of sawtooth frequencies (rated amplitude) and in "
                                   "scanning mode, and write the inverse map (.npz).")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=PRESET_NAMES)
    p.add_argument("--space", default="axes", choices=SPACES,
                   help="axes: the per-axis inverse map (default); whole: the whole-space map "
                        "over the 26 directions through --drive, on the preset's shipped "
                        "inverse map (its favoured set and learned map, maps.whole_space)")
    p.add_argument("--drive", default=None, choices=DRIVES,
                   help=f"--space whole only: the drive strategy (default {WHOLE_DRIVE})")
    p.add_argument("--out", metavar="FILE.npz",
                   help="where to write the map (default map_<preset>.npz or "
                        "whole_<preset>.npz here; the shipped maps are in stickslip_mj/data/)")
    p.add_argument("--grid", type=int, default=None, metavar="N",
                   help=f"--space axes only: frequencies per half-direction (default "
                        f"{DEFAULT_GRID}; --space whole uses the shipped map's)")
    p.add_argument("--nthread", type=int, default=0, help="worker threads (0: all cores)")
    _sweep.add_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Calibrate and write the map; every argument is checked before it runs."""
    if args.space == "whole":
        if args.grid is not None:
            raise UserError(f"--grid {args.grid!r} does not apply to --space whole, which "
                            f"measures through the preset's shipped inverse map; leave it out")
        return _run_whole(args)
    if args.drive is not None:
        raise UserError(f"--drive {args.drive} does not apply to --space axes, which drives one "
                        f"axis at a time; leave it out or give --space whole")
    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    _args.integer("--grid", args.grid, low=2, high=_args.MAX_CALIBRATION_GRID)
    _args.threads("--nthread", args.nthread)
    out = args.out if args.out is not None else f"map_{args.preset}.npz"
    _args.output_file("--out", out, suffix=".npz")
    sched = _sweep.scheduler(args)
    runs = _cost.calibration_runs(args.grid)
    estimate = _cost.guard(f"calibrate --grid {args.grid} ({runs} runs)",
                           _cost.simulated_seconds(runs), _cost.cores(sched, runs),
                           allow_long=args.allow_long, fix="lower --grid", quiet=args.json)
    built = build_model(args.preset)
    with _sweep.sweeper(sched) as sweeper, \
            Progress(f"calibrate {args.preset}", enabled=not args.json) as progress:
        _cost.say(estimate)
        measurer = swept_measure(sweeper, resume=_sweep.resume_dir(args),
                                 settings=dict(preset=args.preset, grid=args.grid))
        inv = calibrate(built, grid=args.grid, nthread=args.nthread, progress=progress,
                        measurer=measurer)
    text = json_text(dict(map=out, provenance=inv.provenance, u_limits=inv.u_limits.tolist(),
                          mode_switch=inv.mode_switch.tolist(), table=inv.table()))
    with writing(out):
        inv.save(out)
    if args.json:
        print(text)
        return 0
    print(f"preset {args.preset}: inverse map written to {out}")
    print(f"  u_limits  x {inv.u_limits[0] * 1e3:.3f} mm/s, y {inv.u_limits[1] * 1e3:.3f} mm/s, "
          f"theta {inv.u_limits[2]:.4f} rad/s")
    print(f"  scanning below x {inv.mode_switch[0] * 1e3:.3f} mm/s, y "
          f"{inv.mode_switch[1] * 1e3:.3f} mm/s, theta {inv.mode_switch[2]:.4f} rad/s")
    print("  half-dir  f (Hz)  speed (mm/s | rad/s)  repeat")
    for h, (axis, sign) in enumerate(HALF_DIRECTIONS):
        hm = inv.halves[h]
        scale = 1.0 if axis.value == "theta" else 1e3
        for f, s, r in zip(hm.frequency, hm.speed, hm.repeat, strict=True):
            print(f"  {axis.value}{'+' if sign > 0 else '-':<6} {f:7.1f}  {s * scale:10.4f}  "
                  f"{r * scale:9.2e}")
        print(f"  {axis.value}{'+' if sign > 0 else '-':<6} scanning gain {hm.scan_gain:.4g} "
              f"{'rad' if axis.value == 'theta' else 'm'}/V")
    return 0


def _run_whole(args: argparse.Namespace) -> int:
    """``--space whole``: measure the whole space, write whole.npz, print the favoured set."""
    from stickslip_mj.maps.whole_space import (
        favoured_set,
        measure_whole_space,
        whole_space_requests,
    )

    _args.threads("--nthread", args.nthread)
    args.drive = WHOLE_DRIVE if args.drive is None else args.drive
    out = args.out if args.out is not None else f"whole_{args.preset}.npz"
    _args.output_file("--out", out, suffix=".npz")
    sched = _sweep.scheduler(args)
    built = build_model(args.preset)
    inverse = InverseMap.for_model(built)
    runs = len(whole_space_requests(inverse.u_limits)[0])
    estimate = _cost.guard(f"calibrate --space whole ({runs} runs)",
                           _cost.simulated_seconds(runs), _cost.cores(sched, runs),
                           allow_long=args.allow_long,
                           fix="give --scheduler local or a cluster's address", quiet=args.json)
    with _sweep.sweeper(sched) as sweeper, \
            Progress(f"whole space {args.preset}", enabled=not args.json) as progress:
        _cost.say(estimate)
        measurer = swept_measure(sweeper, resume=_sweep.resume_dir(args),
                                 settings=dict(preset=args.preset, space="whole",
                                               drive=args.drive))
        data = measure_whole_space(built, inverse, drive=args.drive, nthread=args.nthread,
                                   progress=progress, measurer=measurer)
    fs = favoured_set(data)
    summary = dict(map=out, provenance=data.provenance, drive=data.drive,
                   requests=len(data.requested), favoured=len(fs.vectors), kappa=fs.kappa,
                   threshold=fs.threshold,
                   directions=[dict(pattern=p.tolist(), speed_m_per_s=float(v), c=float(c))
                               for p, v, c in zip(fs.patterns, fs.speeds, fs.c, strict=True)])
    text = json_text(summary)
    with writing(out):
        data.save(out)
    if args.json:
        print(text)
        return 0
    print(f"preset {args.preset}: whole-space map ({len(data.requested)} requests, drive "
          f"{data.drive}) written to {out}")
    print(f"  favoured: {len(fs.vectors)} of 26 directions below c = {fs.threshold:g}, "
          f"kappa {fs.kappa:.3f}")
    for p, v, c in zip(fs.patterns, fs.speeds, fs.c, strict=True):
        print(f"  {p.astype(int).tolist()!s:14s} up to {v * 1e3:6.2f} mm/s (scaled), c {c:.3f}")
    return 0
