"""``stickslip render``: replay a trajectory offscreen (EGL) into a snapshot sheet and a video."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from stickslip_mj.errors import UserError

DEFAULT_OUT = Path("stickslip-out") / "render"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``render`` parser and set ``func=run``."""
    from stickslip_mj.viz.render import CAMERAS, MAX_SIZE

    p = subparsers.add_parser(
        "render",
        help="render a trajectory (.npz) to a snapshot sheet and a video with EGL",
        description="Replay the recorded states of RUN.npz into the scene offscreen (EGL) and "
        "write RUN_snapshots.png (initial, intermediate and final configurations with the path, "
        "the world and a scale bar) and RUN.mp4 (or RUN.gif without ffmpeg). See docs/render.md.",
    )
    p.add_argument("run_file", metavar="RUN.npz", type=Path, help="trajectory file")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output dir ({DEFAULT_OUT})")
    p.add_argument("--camera", default="top", help=f"{' or '.join(CAMERAS)} (default top)")
    p.add_argument("--width", default="640", help=f"image width, px, 1..{MAX_SIZE} (640)")
    p.add_argument("--height", default="480", help=f"image height, px, 1..{MAX_SIZE} (480)")
    p.add_argument("--fps", default="30", help="video frames per second (30)")
    p.add_argument("--video-seconds", default=None,
                   help="video length, s (default: the run's duration clipped to 10..60 s)")
    p.add_argument("--panels", default="4", help="snapshots on the sheet (4)")
    p.add_argument("--no-video", action="store_true", help="write the snapshot sheet only")
    p.set_defaults(func=run)


def _number(name: str, text: str, *, lo: float, hi: float, integer: bool = False) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and lo <= v <= hi) or (integer and v != int(v)):
        kind = "an integer" if integer else "a number"
        raise UserError(f"--{name} must be {kind} from {lo:g} to {hi:g}, got {text!r}")
    return int(v) if integer else v


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; bad input raises :class:`UserError`."""
    from stickslip_mj.physics.trajectory import Trajectory
    from stickslip_mj.viz.render import (
        CAMERAS,
        MAX_SIZE,
        Renderer,
        nearest_samples,
        replay_model,
        snapshot_sheet,
        snapshots,
    )
    from stickslip_mj.viz.video import MAX_FPS, video_times, write_video

    width = _number("width", args.width, lo=1, hi=MAX_SIZE, integer=True)
    height = _number("height", args.height, lo=1, hi=MAX_SIZE, integer=True)
    fps = _number("fps", args.fps, lo=1, hi=MAX_FPS)
    panels = _number("panels", args.panels, lo=1, hi=16, integer=True)
    vsec = None if args.video_seconds is None else _number(
        "video-seconds", args.video_seconds, lo=0.1, hi=3600)
    if args.camera not in CAMERAS:
        raise UserError(f"unknown --camera {args.camera!r}; choose one of {', '.join(CAMERAS)}")
    traj = Trajectory.load(args.run_file)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create --out {str(out)!r}: {exc.strerror}") from None
    stem = args.run_file.stem
    built, matches = replay_model(traj)
    if not matches:
        print(f"note: {args.run_file} was recorded with model hash "
              f"{str(traj.meta.get('model_hash'))[:12]}, the model files now hash "
              f"{built.model_hash[:12]}; rendering with the current model")
    snaps = snapshots(traj, panels=panels, camera=args.camera, width=width, height=height,
                      built=built)
    fig = snapshot_sheet(snaps, title=f"{stem} ({traj.meta.get('preset')}, {args.camera} camera)")
    from stickslip_mj.viz.plots import save_figure

    sheet = save_figure(fig, out / f"{stem}_snapshots.png", dpi=150)
    print(f"wrote {sheet} ({len(snaps.times)} panels, scale bar {snaps.bar_length * 1e3:g} mm)")
    if args.no_video:
        return 0
    times, speed = video_times(traj, fps, vsec)
    with Renderer(traj, camera=args.camera, width=width, height=height, built=built) as r:
        frames = (r.render(int(i), overlay=True) for i in nearest_samples(traj, times))
        path = write_video(frames, out / f"{stem}.mp4", fps=fps, total=len(times))
    print(f"wrote {path} ({len(times)} frames at {fps:g} fps, {len(times) / fps:.3g} s; "
          f"playback {speed:.3g} simulated s per video s)")
    return 0
