"""``stickslip demo``: the main job; Section IV on the physics model, with figures and a video."""

from __future__ import annotations

import argparse

from stickslip_mj.apps.demo import run_demo
from stickslip_mj.cli import _args
from stickslip_mj.closed_loop.episodes import CONTROLLERS
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.core.outputs import json_text, output_set
from stickslip_mj.core.resources import SCENARIO_DIR
from stickslip_mj.physics.params import DEFAULT_PRESET, PRESET_NAMES

SCENARIO = SCENARIO_DIR / "paper_sim.toml"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="the main job: Section IV on the physics model",
                       description="Run the paper's Section IV scenario with both controllers "
                                   "on the physics model (and on the paper's kinematic model "
                                   "for comparison), drive the robot open-loop along each "
                                   "favoured half-axis, and write figures, a snapshot sheet "
                                   "and a video.")
    p.add_argument("--out", default="stickslip-out", metavar="DIR")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=PRESET_NAMES)
    p.add_argument("--scenario", default=str(SCENARIO), metavar="FILE")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="simulated time of the physics runs (default: the scenario's)")
    p.add_argument("--no-video", action="store_true", help="skip the snapshot sheet and video")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check every argument and the scenario, run the demo, and print where everything is."""
    out = _args.output_dir("--out", args.out)
    if args.t_end is not None:
        _args.number("--t-end", args.t_end, low=0.0, low_open=True, unit="s")
    scenario = load_scenario(args.scenario)
    _args.physics_run("--t-end", args.t_end, scenario, preset=args.preset,
                      runs=len(CONTROLLERS))
    with output_set(out) as stage:
        summary = run_demo(stage, scenario, preset=args.preset, t_end=args.t_end,
                           video=not args.no_video, report=out, quiet=args.json)
    nav = summary["navigation"]
    if args.json:
        print(json_text(summary))
        return 0
    print(f"stickslip demo ({args.preset}) finished in {summary['wall_s']} s; outputs in {out}/")
    print(f"  open-loop paths along +-x, +-y, +-theta: {summary['axes']['figure']}")
    for label, r in nav["physics"].items():
        t100 = r["time_to_100um_s"]
        print(f"  physics {label:11s}: final distance {r['final_distance_m']:.3g} m, "
              f"fluctuation {r['fluctuation_m']:.3g} m, within 100 um at "
              f"{'never' if t100 is None else f'{t100:.2f} s'}, min clearance "
              f"{r['min_clearance_m'] * 1e3:.2f} mm, collided {r['collided']}, velocity-error "
              f"share {r['velocity_error_share']:.1%}")
    for label, r in nav["kinematic"].items():
        print(f"  kinematic {label:9s}: final distance {r['final_distance_m']:.3g} m")
    print(f"  Figs. 5-7 (physics and kinematic): {out}/fig5_*.png, fig6_*.png, fig7_*.png")
    if "render" in summary:
        print(f"  snapshot sheet: {summary['render']['snapshot_sheet']}")
        print(f"  video: {summary['render']['video']}")
    print(f"  summary: {summary['summary']}")
    return 0
