"""The demo, the package's main job: Section IV on the physics model, with figures and a video.

:func:`run_demo` drives the robot open-loop along each favoured half-axis, runs the scenario's
two controllers on the paper's kinematic model and on the physics, and writes the figures
(Figs. 5-7 for both models), a snapshot sheet and a video of the physics run of the favoured
law, and ``summary.json``. ``stickslip demo`` parses its arguments, checks them and calls it.

The parts that do not need each other run side by side (``workers=2``): a worker process runs
the open-loop axes and the kinematic model (and draws their figures) while this process runs
the physics of both laws (one thread each); then two worker processes render the two halves of
the video, each into its own GL context and H.264 segment, while this process saves the runs
and draws the physics figures and the snapshot sheet; the segments are joined without
re-encoding. Every number and every saved run is the same bits as with ``workers=1`` (all in
this process, one part after another): no part reads another's result but the video's, which
reads the saved run. ``summary.json`` records each part's wall and CPU time.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import pathlib
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor

from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.closed_loop.scenario import PhysicsScenario
from stickslip_mj.core import engine
from stickslip_mj.core.outputs import json_text
from stickslip_mj.core.progress import Progress
from stickslip_mj.figures.plots import axes_figure, save_figure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.render.renderer import Look

DEMO_LOOK = Look(reflection=False, tolerance=0.25, detail=(12, 4), shadow_size=1024)
"""The demo video's look: lighter than ``stickslip render``'s at about the same picture
(benchmarks/demo_video.py measures both: docs/cost.md)."""
DEMO_FPS = 20.0  # frames per video second: the robot moves at most 1.9 px a frame at 10 mm/s

AXES_DRIVES = {
    "+x": (Axis.X, 1), "-x": (Axis.X, -1), "+y": (Axis.Y, 1), "-y": (Axis.Y, -1),
    "+theta": (Axis.THETA, 1), "-theta": (Axis.THETA, -1),
}
"""The open-loop drives of :func:`axes_demo`: half-axis label -> (axis, sign)."""


@contextlib.contextmanager
def timed(timings: dict, name: str) -> Iterator[None]:
    """Record the block's wall and CPU time (this process's, all its threads) under ``name``."""
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        yield
    finally:
        timings[name] = {"wall_s": round(time.perf_counter() - w0, 2),
                         "cpu_s": round(time.process_time() - c0, 2)}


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


def kinematic_demo(folder: pathlib.Path, scenario: PhysicsScenario, *,
                   report: pathlib.Path | None = None) -> dict:
    """Section IV on the paper's kinematic model, both controllers; Figs. 5-7 (kinematic).

    Returns:
        ``{"kinematic": {law: summary}, "figures": {name: path}}``.
    """
    from controllers import simulate
    from stickslip_mj.closed_loop.episodes import CONTROLLERS
    from stickslip_mj.figures.navigation import navigation_figures

    report = folder if report is None else report
    nav = scenario.navigation_function()
    kin = {}
    for kind in CONTROLLERS:
        kin[kind] = simulate(scenario.world, nav, scenario.make_controller(kind, nav),
                             scenario.error_model(), q0=scenario.start,
                             dt=scenario.controller.dt, t_end=scenario.simulation.t_end,
                             seed=scenario.simulation.seed)
    files = {}
    for name, fig in navigation_figures(scenario.world, {f"kinematic {k}": v
                                                          for k, v in kin.items()}).items():
        files[f"{name}_kinematic"] = str(report / save_figure(
            fig, folder / f"{name}_kinematic.png").name)
    return {"kinematic": {k: v.summary() for k, v in kin.items()}, "figures": files}


def physics_demo(scenario: PhysicsScenario, preset: str, t_end: float | None, *,
                 quiet: bool = False) -> list[LoopResult]:
    """Section IV on the physics, both controllers in one batch (a thread each)."""
    from stickslip_mj.closed_loop.episodes import CONTROLLERS, run_physics

    with Progress("physics, both controllers", enabled=not quiet) as progress:
        return run_physics(scenario, CONTROLLERS, preset=preset, t_end=t_end,
                           progress=progress)


def save_physics(folder: pathlib.Path, scenario: PhysicsScenario, phys: list[LoopResult], *,
                 report: pathlib.Path | None = None) -> dict:
    """Write the physics runs (trajectory and control log) and Figs. 5-7 (physics).

    Returns:
        ``{"physics": {law: summary and files}, "figures": {name: path}}``.
    """
    from stickslip_mj.closed_loop.episodes import save_result
    from stickslip_mj.figures.navigation import navigation_figures

    report = folder if report is None else report
    runs = {}
    for r in phys:
        traj, log = save_result(r, folder, f"physics_{r.label}")
        runs[r.label] = dict(r.summary(), trajectory=str(report / traj.name),
                             control_log=str(report / log.name))
    files = {}
    for name, fig in navigation_figures(scenario.world, {f"physics {r.label}": r
                                                          for r in phys}).items():
        files[f"{name}_physics"] = str(report / save_figure(
            fig, folder / f"{name}_physics.png").name)
    return {"physics": runs, "figures": files}


def sheet_demo(folder: pathlib.Path, result: LoopResult, *,
               report: pathlib.Path | None = None) -> str:
    """The snapshot sheet (like the paper's Fig. 10) of one physics run; returns its path."""
    from stickslip_mj.render.renderer import snapshot_sheet, snapshots
    from stickslip_mj.render.replay import replay_model

    report = folder if report is None else report
    built, _ = replay_model(result.trajectory)
    snaps = snapshots(result.trajectory, panels=4, camera="top", width=640, height=480,
                      built=built)
    fig = snapshot_sheet(snaps, title=f"physics, {result.label} controller (top camera)")
    return str(report / save_figure(fig, folder / f"snapshots_{result.label}.png",
                                    dpi=150).name)


def video_part(run: pathlib.Path, path: pathlib.Path, part: int, parts: int, *,
               fps: float = DEMO_FPS, seconds: float | None = None) -> dict:
    """Render part ``part`` of ``parts`` of the demo's video of a saved run into ``path``.

    The frames are the demo's (:data:`DEMO_LOOK`, top camera, 640 x 480; ``fps`` and the video's
    length ``seconds`` as render.video.video_times takes them); part k holds frames
    [k n / parts, (k + 1) n / parts). Runs in a worker process.

    Returns:
        The file written, its frames, the playback speed and the part's wall and CPU time.
    """
    from stickslip_mj.physics.trajectory import Trajectory
    from stickslip_mj.render.renderer import Renderer
    from stickslip_mj.render.replay import nearest_samples
    from stickslip_mj.render.video import video_times, write_video

    timings: dict = {}
    with timed(timings, "part"):
        traj = Trajectory.load(run)
        times, speed = video_times(traj, fps, seconds)
        lo, hi = part * len(times) // parts, (part + 1) * len(times) // parts
        with Renderer(traj, camera="top", width=640, height=480, look=DEMO_LOOK) as r:
            frames = (r.render(int(i), overlay=True)
                      for i in nearest_samples(traj, times[lo:hi]))
            out = write_video(frames, path, fps=fps, total=hi - lo, progress=False)
    return {"path": str(out), "frames": hi - lo, "playback_speed": speed, **timings["part"]}


def _side(folder: pathlib.Path, scenario: PhysicsScenario, preset: str,
          report: pathlib.Path) -> tuple[dict, dict, dict]:
    """The open-loop axes and the kinematic model, with their figures (a worker's share)."""
    timings: dict = {}
    with timed(timings, "open-loop axes"):
        axes = axes_demo(folder, preset, report=report)
    with timed(timings, "kinematic model, figures"):
        kin = kinematic_demo(folder, scenario, report=report)
    return axes, kin, timings


def _return_freed_memory() -> None:
    """Give the heap's freed pages back to the system (glibc's ``malloc_trim``; elsewhere none).

    The physics' many small allocations leave about 50 MB per simulated second freed but held
    (measured: 1 s of both laws, 206 MB resident, 154 MB after the trim); handing it back
    before the video's two workers start keeps the demo's processes together under 2 GB.
    """
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _call(pool: ProcessPoolExecutor | None, fn, *args) -> Future:
    """``fn(*args)`` in the pool, or here and now (a finished future) without one."""
    if pool is not None:
        return pool.submit(fn, *args)
    done: Future = Future()
    done.set_result(fn(*args))
    return done


def run_demo(folder: pathlib.Path, scenario: PhysicsScenario, *, preset: str,
             t_end: float | None = None, video: bool = True,
             report: pathlib.Path | None = None, quiet: bool = False, workers: int = 2) -> dict:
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
        workers: 2: the independent parts side by side in worker processes (see the module's
            docstring); 1: every part here, one after another. The results are the same bits.

    Returns:
        The summary, as also written to ``summary.json``.

    Raises:
        SimulationError: A run failed, or a result is not finite.
    """
    from stickslip_mj.render.video import ffmpeg_available, join_videos

    report = folder if report is None else report
    t0 = time.perf_counter()
    timings: dict = {}
    parts = 2 if workers > 1 and video and ffmpeg_available() else 1
    with contextlib.ExitStack() as stack:
        pool = None
        if workers > 1:
            pool = stack.enter_context(ProcessPoolExecutor(
                max_workers=2, mp_context=multiprocessing.get_context("spawn")))
            stack.callback(pool.shutdown, cancel_futures=True)
        side = _call(pool, _side, folder, scenario, preset, report)
        with timed(timings, "physics, both laws"):
            phys = physics_demo(scenario, preset, t_end, quiet=quiet)
        _return_freed_memory()
        with timed(timings, "save runs, physics figures"):
            saved = save_physics(folder, scenario, phys, report=report)
        summary: dict = {}
        if video:
            favoured = next(r for r in phys if r.label == "favoured")
            run = folder / f"physics_{favoured.label}.npz"
            name = f"physics_{favoured.label}.mp4"
            segs = [_call(pool, video_part, run, folder / (f".part{k}_{name}" if parts > 1
                                                           else name), k, parts)
                    for k in range(parts)]
            with timed(timings, "snapshot sheet"):
                sheet = sheet_demo(folder, favoured, report=report)
            with Progress("video", enabled=not quiet) as progress:
                done = []
                for k, seg in enumerate(segs):
                    done.append(seg.result())
                    progress((k + 1) / len(segs))
            for k, d in enumerate(done):
                timings[f"video part {k + 1} of {len(done)}"] = {
                    "wall_s": d["wall_s"], "cpu_s": d["cpu_s"]}
            path = pathlib.Path(done[0]["path"])
            if parts > 1:
                path = join_videos([pathlib.Path(d["path"]) for d in done], folder / name)
            summary["render"] = {"snapshot_sheet": sheet, "video": str(report / path.name),
                                 "video_frames": sum(d["frames"] for d in done),
                                 "fps": DEMO_FPS, "playback_speed": done[0]["playback_speed"]}
        axes, kin, side_timings = side.result()
        timings.update(side_timings)
    summary = {"axes": axes, "navigation": {
        "scenario": scenario.name, "physics": saved["physics"], "kinematic": kin["kinematic"],
        "figures": {**kin["figures"], **saved["figures"]}}, **summary}
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    summary["workers"] = workers
    summary["timings"] = timings
    summary["engine"] = engine.versions()
    summary["summary"] = str(report / "summary.json")
    text = json_text(summary, indent=2)
    (folder / "summary.json").write_text(text + "\n")
    return summary
