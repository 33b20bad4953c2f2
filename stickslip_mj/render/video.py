"""Video of a rendered trajectory: frame times, playback speed, and MP4 (or GIF) writing."""

from __future__ import annotations

import os
import pathlib
import sys
from collections.abc import Iterable

import numpy as np

from stickslip_mj.core.files import atomic_path
from stickslip_mj.physics.trajectory import Trajectory

MIN_VIDEO_S = 10.0  # shorter runs are slowed down to this length, s
MAX_VIDEO_S = 60.0  # longer runs are sped up to this length, s
MAX_FPS = 240.0

FRAME_COST_S = 0.2
"""What one video frame costs to render, s: the fewest measured by benchmarks/render_fps.py on
Mesa's llvmpipe (0.19 s at 64x48 and 0.31 s at 640x480, top camera, on a loaded 2-core machine):
most of it is the 4096 x 4096 shadow map, drawn whatever the image size. A GPU is faster."""
MAX_RENDER_S = 3600.0
"""The longest render (frames x :data:`FRAME_COST_S`) a command runs without ``--allow-long``."""


def render_cost(frames: int) -> float:
    """The estimated time to render ``frames`` video frames here, s (a lower bound on CPU)."""
    return frames * FRAME_COST_S


def duration_text(seconds: float) -> str:
    """A duration in the unit that reads best: ``"48 h"``, ``"12 min"``, ``"40 s"``."""
    if seconds >= 3600:
        return f"{seconds / 3600:.3g} h"
    if seconds >= 60:
        return f"{seconds / 60:.3g} min"
    return f"{seconds:.3g} s"


def video_times(traj: Trajectory, fps: float, video_seconds: float | None = None
                ) -> tuple[np.ndarray, float]:
    """Frame times and the playback speed (simulated seconds per video second).

    By default the video lasts the run's duration clipped to [MIN_VIDEO_S, MAX_VIDEO_S]: a run
    shorter than 10 s is slowed down to 10 s, a run of 10-60 s plays in real time, a longer run is
    sped up to 60 s.

    Args:
        traj: the trajectory.
        fps: frames per video second.
        video_seconds: video length, s, instead of the default rule.

    Returns:
        Times (n,), s, evenly spaced from the first to the last sample, and the speed.
    """
    dur = traj.duration
    length = video_seconds if video_seconds is not None else min(max(dur, MIN_VIDEO_S), MAX_VIDEO_S)
    n = max(int(round(length * fps)), 1)
    times = traj.t[0] + np.arange(n) * (dur / max(n - 1, 1))
    return times, dur / length


def ffmpeg_available() -> bool:
    """Whether imageio-ffmpeg and its ffmpeg binary are present."""
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:  # noqa: BLE001 - ImportError or RuntimeError (no binary)
        return False
    return True


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, *, fps: float,
                total: int | None = None, progress: bool | None = None) -> pathlib.Path:
    """Write frames to an MP4 (H.264, through imageio-ffmpeg) or, without ffmpeg, a GIF.

    The file is written under a temporary name in the same folder and renamed onto the target,
    so a reader never sees a partial video.

    Args:
        frames: images, each (H, W, 3) uint8, all of one size; consumed lazily.
        path: target; its suffix is replaced by ``.gif`` when ffmpeg is unavailable.
        fps: frames per second.
        total: number of frames, for the progress bar.
        progress: show a tqdm bar; default only when stderr is a terminal.

    Returns:
        The path written.
    """
    import imageio.v2 as iio
    from tqdm import tqdm

    path = pathlib.Path(path)
    mp4 = ffmpeg_available()
    if not mp4:
        path = path.with_suffix(".gif")
    path.parent.mkdir(parents=True, exist_ok=True)
    show = sys.stderr.isatty() if progress is None else progress
    with atomic_path(path) as tmp:
        if mp4:
            writer = iio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                    quality=8, pixelformat="yuv420p", macro_block_size=2,
                                    ffmpeg_log_level="error")
        else:
            writer = iio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        with writer:
            for frame in tqdm(frames, total=total, disable=not show, unit="frame",
                              desc=path.name):
                writer.append_data(_even(frame) if mp4 else frame)
    return path


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad to even width and height (yuv420p needs them) by repeating the last row/column."""
    h, w = frame.shape[:2]
    if h % 2 or w % 2:
        frame = np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
    return frame


def join_videos(parts: list[pathlib.Path], path: str | os.PathLike) -> pathlib.Path:
    """Join MP4 segments of one encoding (:func:`write_video`'s) into ``path`` without re-encoding.

    ffmpeg's concat demuxer copies the H.264 streams one after another; the segments are removed
    once the joined file is in place (written under a temporary name, then renamed).

    Raises:
        SimulationError: ffmpeg failed (its last line of output).
    """
    import subprocess

    import imageio_ffmpeg

    from stickslip_mj.core.errors import SimulationError

    path = pathlib.Path(path)
    listing = path.with_name(f".{path.stem}_parts.txt")
    listing.write_text("".join(f"file '{p.resolve()}'\n" for p in parts))
    try:
        with atomic_path(path) as tmp:
            done = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-f",
                                   "concat", "-safe", "0", "-i", str(listing), "-c", "copy",
                                   "-f", "mp4", str(tmp)], capture_output=True, text=True)
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["no output"])[-1]
                raise SimulationError(f"joining the video's parts failed: {last[:200]}")
    finally:
        listing.unlink(missing_ok=True)
    for p in parts:
        p.unlink(missing_ok=True)
    return path
