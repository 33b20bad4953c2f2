"""``stickslip render``: replay a trajectory offscreen (EGL) into a snapshot sheet and a video."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stickslip_mj.cli import _args
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.outputs import json_text, output_set

DEFAULT_OUT = Path("stickslip-out") / "render"
MAX_PANELS = 16


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``render`` parser and set ``func=run``."""
    from stickslip_mj.render.framing import CAMERAS
    from stickslip_mj.render.renderer import MAX_SIZE

    p = subparsers.add_parser(
        "render",
        help="render a trajectory (.npz) to a snapshot sheet and a video with EGL",
        description="Replay the recorded states of RUN.npz into the scene offscreen (EGL) and "
        "write RUN_snapshots.png (initial, intermediate and final configurations with the path, "
        "the world and a scale bar) and RUN.mp4 (or RUN.gif without ffmpeg). See docs/render.md.",
    )
    p.add_argument("run_file", metavar="RUN.npz", type=_args.path_arg, nargs="+",
                   help="trajectory file; for a run of several robots, every robot's file "
                        "(RUN_robot0.npz RUN_robot1.npz ...), replayed into one scene")
    p.add_argument("--out", type=_args.path_arg, default=DEFAULT_OUT,
                   help=f"output dir ({DEFAULT_OUT})")
    p.add_argument("--camera", default="top", help=f"{' or '.join(CAMERAS)} (default top)")
    p.add_argument("--width", default="640", help=f"image width, px, 1..{MAX_SIZE} (640)")
    p.add_argument("--height", default="480", help=f"image height, px, 1..{MAX_SIZE} (480)")
    p.add_argument("--fps", default=None, help="video frames per second (30)")
    p.add_argument("--video-seconds", default=None,
                   help="video length, s (default: the run's duration clipped to 10..60 s)")
    p.add_argument("--panels", default="4", help=f"snapshots on the sheet, 1..{MAX_PANELS} (4)")
    p.add_argument("--no-video", action="store_true", help="write the snapshot sheet only")
    p.add_argument("--allow-long", action="store_true",
                   help="render a video estimated to take over an hour (frames x ~0.2 s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; every argument and the output folder are checked before rendering."""
    import numpy as np

    from stickslip_mj.figures.plots import save_figure
    from stickslip_mj.physics.trajectory import Trajectory
    from stickslip_mj.render.framing import CAMERAS
    from stickslip_mj.render.renderer import (
        MAX_SIZE,
        Renderer,
        snapshot_sheet,
        snapshots,
    )
    from stickslip_mj.render.replay import nearest_samples, replay_model
    from stickslip_mj.render.video import (
        FRAME_COST_S,
        MAX_FPS,
        MAX_RENDER_S,
        duration_text,
        render_cost,
        video_times,
        write_video,
    )

    width = _args.integer("--width", args.width, low=1, high=MAX_SIZE)
    height = _args.integer("--height", args.height, low=1, high=MAX_SIZE)
    if args.no_video:
        for flag, given in (("--fps", args.fps), ("--video-seconds", args.video_seconds)):
            if given is not None:
                raise UserError(f"{flag} {given} does not apply with --no-video, which writes "
                                f"the snapshot sheet only; leave one of them out")
    fps = _args.number("--fps", "30" if args.fps is None else args.fps, low=1, high=MAX_FPS,
                       unit="fps")
    panels = _args.integer("--panels", args.panels, low=1, high=MAX_PANELS)
    vsec = None if args.video_seconds is None else _args.number(
        "--video-seconds", args.video_seconds, low=0.1, high=3600, unit="s")
    if args.camera not in CAMERAS:
        raise UserError(f"unknown --camera {args.camera!r}; choose one of {', '.join(CAMERAS)}")
    out = _args.output_dir("--out", args.out)
    trajs = [Trajectory.load(f) for f in args.run_file]
    for f, tr in zip(args.run_file, trajs, strict=True):
        t = np.asarray(tr.t, float)
        if len(t) < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
            raise UserError(f"{f}: its times must increase from sample to sample "
                            f"(a run of at least two samples); cannot replay it")
    traj = trajs[0]
    first = args.run_file[0]
    stem = first.stem if len(trajs) == 1 else first.stem.removesuffix("_robot0")
    times, speed = video_times(traj, fps, vsec)
    cost = 0.0 if args.no_video else render_cost(len(times))
    estimate = (f"{len(times)} frames at about {FRAME_COST_S:g} s each is about "
                f"{duration_text(cost)}")
    if cost > MAX_RENDER_S and not args.allow_long:
        raise UserError(f"the video of {estimate}; lower --fps or --video-seconds, give "
                        f"--no-video, or --allow-long to render it anyway")
    if cost > 60 and not args.json:
        print(f"note: rendering {estimate}", file=sys.stderr)
    built, matches = replay_model(trajs)
    note = None if matches else (
        f"{first} was recorded with model hash {str(traj.meta.get('model_hash'))[:12]}, "
        f"the model files now hash {built.model_hash[:12]}; rendering with the current model")
    if note and not args.json:
        print(f"note: {note}")
    with output_set(out) as stage:
        snaps = snapshots(trajs, panels=panels, camera=args.camera, width=width, height=height,
                          built=built)
        fig = snapshot_sheet(snaps, title=f"{stem} ({traj.meta.get('preset')}, {args.camera} "
                                          f"camera)")
        sheet = out / save_figure(fig, stage / f"{stem}_snapshots.png", dpi=150).name
        video = None
        if not args.no_video:
            with Renderer(trajs, camera=args.camera, width=width, height=height,
                          built=built) as r:
                frames = (r.render(int(i), overlay=True) for i in nearest_samples(traj, times))
                video = out / write_video(frames, stage / f"{stem}.mp4", fps=fps,
                                          total=len(times),
                                          progress=False if args.json else None).name
        summary = dict(
            trajectory=str(first) if len(trajs) == 1 else [str(f) for f in args.run_file],
            snapshot_sheet=str(sheet),
            panels=len(snaps.times), scale_bar_m=float(snaps.bar_length),
            video=None if video is None else str(video),
            video_frames=None if video is None else len(times),
            fps=fps, playback_speed=None if video is None else float(speed),
            model_hash_matches=bool(matches), note=note)
        text = json_text(summary)
    if args.json:
        print(text)
        return 0
    print(f"wrote {sheet} ({len(snaps.times)} panels, scale bar {snaps.bar_length * 1e3:g} mm)")
    if video is not None:
        print(f"wrote {video} ({len(times)} frames at {fps:g} fps, {len(times) / fps:.3g} s; "
              f"playback {speed:.3g} simulated s per video s)")
    return 0
