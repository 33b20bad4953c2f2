"""``stickslip demo``: the main job; writes its figures (and later video) to one folder."""

from __future__ import annotations

import argparse
import json
import pathlib
import time

from stickslip_mj.drive import Axis, AxisCommand
from stickslip_mj.model import build_model
from stickslip_mj.params import DEFAULT_PRESET, PRESET_NAMES
from stickslip_mj.plots import axes_figure, save_figure
from stickslip_mj.progress import Progress
from stickslip_mj.sim import run_open_loop

AXES_DRIVES = {
    "+x": (Axis.X, 1), "-x": (Axis.X, -1), "+y": (Axis.Y, 1), "-y": (Axis.Y, -1),
    "+theta": (Axis.THETA, 1), "-theta": (Axis.THETA, -1),
}


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="the main job: run the default demo and write its outputs",
                       description="Drive the robot open-loop along each favoured half-axis "
                                   "and plot the paths.")
    p.add_argument("--out", default="stickslip-out", metavar="DIR")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=PRESET_NAMES)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def axes_demo(out: pathlib.Path, preset: str, progress=None) -> dict:
    """Open-loop drive along each half-axis (1 kHz, 150 V, 0.1 s); writes axes_paths.png."""
    built = build_model(preset)
    cmds = [{a: AxisCommand.stepping(1000.0, 150.0, s)} for a, s in AXES_DRIVES.values()]
    trajs = run_open_loop(built, cmds, 0.1, soft_start=0.03, nthread=0, progress=progress)
    named = dict(zip(AXES_DRIVES, trajs, strict=True))
    fig = axes_figure(named, rot=("+theta", "-theta"))
    path = save_figure(fig, out / "axes_paths.png")
    ends = {k: [float(v) for v in tr.pose[-1]] for k, tr in named.items()}
    return {"axes_paths": str(path), "final_pose": ends}


def run(args: argparse.Namespace) -> int:
    """Run the demo and print where everything is."""
    out = pathlib.Path(args.out)
    t0 = time.perf_counter()
    with Progress("open-loop axes", enabled=not args.json) as progress:
        summary = axes_demo(out, args.preset, progress)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"stickslip demo ({args.preset}) finished in {summary['wall_s']} s")
        print(f"  open-loop paths along +-x, +-y, +-theta: {summary['axes_paths']}")
    return 0
