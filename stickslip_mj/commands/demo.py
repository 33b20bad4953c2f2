"""``stickslip demo``: the main job; Section IV on the physics model, with figures and a video."""

from __future__ import annotations

import argparse
import json
import pathlib
import time

from stickslip_mj.errors import UserError
from stickslip_mj.files import atomic_path
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import DEFAULT_PRESET, PRESET_NAMES
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.progress import Progress
from stickslip_mj.resources import SCENARIO_DIR
from stickslip_mj.resources import scenario_path as resolve_scenario
from stickslip_mj.viz.plots import axes_figure, save_figure

AXES_DRIVES = {
    "+x": (Axis.X, 1), "-x": (Axis.X, -1), "+y": (Axis.Y, 1), "-y": (Axis.Y, -1),
    "+theta": (Axis.THETA, 1), "-theta": (Axis.THETA, -1),
}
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


def axes_demo(out: pathlib.Path, preset: str, progress=None) -> dict:
    """Open-loop drive along each half-axis (1 kHz, 150 V, 0.1 s); writes axes_paths.png."""
    built = build_model(preset)
    cmds = [{a: AxisCommand.stepping(1000.0, 150.0, s)} for a, s in AXES_DRIVES.values()]
    trajs = run_open_loop(built, cmds, 0.1, soft_start=0.03, nthread=0, progress=progress)
    named = dict(zip(AXES_DRIVES, trajs, strict=True))
    fig = axes_figure(named, rot=("+theta", "-theta"))
    path = save_figure(fig, out / "axes_paths.png")
    return {"figure": str(path),
            "final_pose": {k: [float(v) for v in tr.pose[-1]] for k, tr in named.items()}}


def navigation_demo(out: pathlib.Path, scenario_path: str, preset: str, t_end: float | None,
                    quiet: bool) -> tuple[dict, list]:
    """Section IV: both controllers on the kinematic model and on the physics; Figs. 5-7."""
    from controllers import ScenarioError, simulate
    from stickslip_mj.closed_loop.episodes import CONTROLLERS, run_physics, save_result
    from stickslip_mj.closed_loop.scenario import load_scenario
    from stickslip_mj.viz.plots_navigation import navigation_figures

    try:
        scenario = load_scenario(resolve_scenario(scenario_path))
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    nav = scenario.navigation_function()
    kin = {}
    for kind in CONTROLLERS:
        kin[kind] = simulate(scenario.world, nav, scenario.make_controller(kind, nav),
                             scenario.error_model(), q0=scenario.start,
                             dt=scenario.controller.dt, t_end=scenario.simulation.t_end,
                             seed=scenario.simulation.seed)
    with Progress("physics, both controllers", enabled=not quiet) as progress:
        phys = run_physics(scenario, CONTROLLERS, preset=preset, t_end=t_end,
                           progress=progress)
    files = {}
    for name, fig in navigation_figures(scenario.world, {f"kinematic {k}": v
                                                          for k, v in kin.items()}).items():
        files[f"{name}_kinematic"] = str(save_figure(fig, out / f"{name}_kinematic.png"))
    for name, fig in navigation_figures(scenario.world, {f"physics {r.label}": r
                                                          for r in phys}).items():
        files[f"{name}_physics"] = str(save_figure(fig, out / f"{name}_physics.png"))
    runs = {}
    for r in phys:
        traj, log = save_result(r, out, f"physics_{r.label}")
        runs[r.label] = dict(r.summary(), trajectory=str(traj), control_log=str(log))
    kinematic = {k: v.summary() for k, v in kin.items()}
    return {"scenario": scenario_path, "physics": runs, "kinematic": kinematic,
            "figures": files}, phys


def render_demo(out: pathlib.Path, result, quiet: bool) -> dict:
    """Snapshot sheet (like the paper's Fig. 10) and video of one physics run."""
    from stickslip_mj.viz.render import (
        Renderer,
        nearest_samples,
        replay_model,
        snapshot_sheet,
        snapshots,
    )
    from stickslip_mj.viz.video import video_times, write_video

    traj = result.trajectory
    built, _ = replay_model(traj)
    snaps = snapshots(traj, panels=4, camera="top", width=640, height=480, built=built)
    fig = snapshot_sheet(snaps, title=f"physics, {result.label} controller (top camera)")
    sheet = save_figure(fig, out / f"snapshots_{result.label}.png", dpi=150)
    times, speed = video_times(traj, 30.0, None)
    with Renderer(traj, camera="top", width=640, height=480, built=built) as r:
        frames = (r.render(int(i), overlay=True) for i in nearest_samples(traj, times))
        video = write_video(frames, out / f"physics_{result.label}.mp4", fps=30.0,
                            total=len(times), progress=None if not quiet else False)
    return {"snapshot_sheet": str(sheet), "video": str(video), "video_frames": len(times),
            "playback_speed": speed}


def _write_json(path: pathlib.Path, data: dict) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        json.dump(data, f, indent=2)


def run(args: argparse.Namespace) -> int:
    """Run the demo and print where everything is."""
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create --out {str(out)!r}: {exc.strerror}") from None
    t0 = time.perf_counter()
    with Progress("open-loop axes", enabled=not args.json) as progress:
        summary = {"axes": axes_demo(out, args.preset, progress)}
    nav, phys = navigation_demo(out, args.scenario, args.preset, args.t_end, args.json)
    summary["navigation"] = nav
    if not args.no_video:
        favoured = next(r for r in phys if r.label == "favoured")
        summary["render"] = render_demo(out, favoured, args.json)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    _write_json(out / "summary.json", summary)
    if args.json:
        print(json.dumps(summary))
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
    print(f"  summary: {out / 'summary.json'}")
    return 0
