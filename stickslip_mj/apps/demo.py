"""The demo, the package's main job: Section IV on the physics model, with figures and a video.

:func:`run_demo` drives the robot open-loop along each favoured half-axis, runs the scenario's
two controllers on the paper's kinematic model and on the physics, and writes the figures
(Figs. 5-7 for both models), a snapshot sheet and a video of the physics run of the favoured
law, and ``summary.json``. ``stickslip demo`` parses its arguments, checks them and calls it.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable

from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.closed_loop.scenario import PhysicsScenario
from stickslip_mj.core import engine
from stickslip_mj.core.outputs import json_text
from stickslip_mj.core.progress import Progress
from stickslip_mj.figures.plots import axes_figure, save_figure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop

AXES_DRIVES = {
    "+x": (Axis.X, 1), "-x": (Axis.X, -1), "+y": (Axis.Y, 1), "-y": (Axis.Y, -1),
    "+theta": (Axis.THETA, 1), "-theta": (Axis.THETA, -1),
}
"""The open-loop drives of :func:`axes_demo`: half-axis label -> (axis, sign)."""


def axes_demo(folder: pathlib.Path, preset: str, *, report: pathlib.Path | None = None,
              progress: Callable[[float], None] | None = None) -> dict:
    """Open-loop drive along each half-axis (1 kHz, 150 V, 0.1 s); writes axes_paths.png.

    Args:
        folder: Where to write the figure.
        preset: Robot preset.
        report: The folder to name in the summary (default ``folder``).
        progress: Called with the share done.

    Returns:
        ``{"figure": path, "final_pose": {label: [x, y, theta]}}``.
    """
    report = folder if report is None else report
    built = build_model(preset)
    cmds = [{a: AxisCommand.stepping(1000.0, 150.0, s)} for a, s in AXES_DRIVES.values()]
    trajs = run_open_loop(built, cmds, 0.1, soft_start=0.03, nthread=0, progress=progress)
    named = dict(zip(AXES_DRIVES, trajs, strict=True))
    fig = axes_figure(named, rot=("+theta", "-theta"))
    path = save_figure(fig, folder / "axes_paths.png")
    return {"figure": str(report / path.name),
            "final_pose": {k: [float(v) for v in tr.pose[-1]] for k, tr in named.items()}}


def navigation_demo(folder: pathlib.Path, scenario: PhysicsScenario, preset: str,
                    t_end: float | None, *, report: pathlib.Path | None = None,
                    quiet: bool = False) -> tuple[dict, list[LoopResult]]:
    """Section IV: both controllers on the kinematic model and on the physics; Figs. 5-7.

    Args:
        folder: Where to write the figures and the trajectories.
        scenario: The scenario.
        preset: Robot preset of the physics runs.
        t_end: Simulated time of the physics runs, s (default the scenario's).
        report: The folder to name in the summary (default ``folder``).
        quiet: No progress bar.

    Returns:
        The summary (runs, figures) and the physics results.
    """
    from controllers import simulate
    from stickslip_mj.closed_loop.episodes import CONTROLLERS, run_physics, save_result
    from stickslip_mj.figures.navigation import navigation_figures

    report = folder if report is None else report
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
        files[f"{name}_kinematic"] = str(report / save_figure(
            fig, folder / f"{name}_kinematic.png").name)
    for name, fig in navigation_figures(scenario.world, {f"physics {r.label}": r
                                                          for r in phys}).items():
        files[f"{name}_physics"] = str(report / save_figure(
            fig, folder / f"{name}_physics.png").name)
    runs = {}
    for r in phys:
        traj, log = save_result(r, folder, f"physics_{r.label}")
        runs[r.label] = dict(r.summary(), trajectory=str(report / traj.name),
                             control_log=str(report / log.name))
    kinematic = {k: v.summary() for k, v in kin.items()}
    return {"scenario": scenario.name, "physics": runs, "kinematic": kinematic,
            "figures": files}, phys


def render_demo(folder: pathlib.Path, result: LoopResult, *, report: pathlib.Path | None = None,
                quiet: bool = False) -> dict:
    """Snapshot sheet (like the paper's Fig. 10) and video of one physics run.

    Args:
        folder: Where to write them.
        result: The physics run.
        report: The folder to name in the summary (default ``folder``).
        quiet: No progress bar.

    Returns:
        Paths of the sheet and the video, the number of frames and the playback speed.
    """
    from stickslip_mj.render.renderer import (
        Renderer,
        nearest_samples,
        replay_model,
        snapshot_sheet,
        snapshots,
    )
    from stickslip_mj.render.video import video_times, write_video

    report = folder if report is None else report
    traj = result.trajectory
    built, _ = replay_model(traj)
    snaps = snapshots(traj, panels=4, camera="top", width=640, height=480, built=built)
    fig = snapshot_sheet(snaps, title=f"physics, {result.label} controller (top camera)")
    sheet = save_figure(fig, folder / f"snapshots_{result.label}.png", dpi=150)
    times, speed = video_times(traj, 30.0, None)
    with Renderer(traj, camera="top", width=640, height=480, built=built) as r:
        frames = (r.render(int(i), overlay=True) for i in nearest_samples(traj, times))
        video = write_video(frames, folder / f"physics_{result.label}.mp4", fps=30.0,
                            total=len(times), progress=None if not quiet else False)
    return {"snapshot_sheet": str(report / sheet.name), "video": str(report / video.name),
            "video_frames": len(times), "playback_speed": speed}


def run_demo(folder: pathlib.Path, scenario: PhysicsScenario, *, preset: str,
             t_end: float | None = None, video: bool = True,
             report: pathlib.Path | None = None, quiet: bool = False) -> dict:
    """The whole demo: the open-loop axes, Section IV on both models, the video; summary.json.

    Args:
        folder: Where to write every output.
        scenario: The navigation scenario.
        preset: Robot preset.
        t_end: Simulated time of the physics runs, s (default the scenario's).
        video: Also render the snapshot sheet and the video.
        report: The folder to name in the summary (default ``folder``): the command writes into
            a staging folder and reports the final one (stickslip_mj.core.outputs.output_set).
        quiet: No progress bars.

    Returns:
        The summary, as also written to ``summary.json``.

    Raises:
        SimulationError: A run failed, or a result is not finite.
    """
    report = folder if report is None else report
    t0 = time.perf_counter()
    with Progress("open-loop axes", enabled=not quiet) as progress:
        summary: dict = {"axes": axes_demo(folder, preset, report=report, progress=progress)}
    nav, phys = navigation_demo(folder, scenario, preset, t_end, report=report, quiet=quiet)
    summary["navigation"] = nav
    if video:
        favoured = next(r for r in phys if r.label == "favoured")
        summary["render"] = render_demo(folder, favoured, report=report, quiet=quiet)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    summary["engine"] = engine.versions()
    summary["summary"] = str(report / "summary.json")
    text = json_text(summary, indent=2)
    (folder / "summary.json").write_text(text + "\n")
    return summary
