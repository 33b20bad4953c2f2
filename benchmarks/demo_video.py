"""What each of the demo's lighter video settings saves, and how far it moves the image.

``python benchmarks/demo_video.py [RUN.npz] [--frames K] [--rounds R] [--png DIR]`` (default the
demo's favoured physics run, ``stickslip-out/physics_favoured.npz``): renders K frames spread
over the demo's video with ``stickslip render``'s look and with each lighter setting alone, then
all of them (the demo's look), the settings interleaved over R rounds so that the machine's load
falls on each alike. Prints per frame the CPU time (the process's, llvmpipe's threads included)
and the wall time, the CPU time against the full look, and the image difference against the
full look: the largest and the mean absolute difference of a channel (0-255) and the share of
pixels that differ at all. With ``--png`` the middle frame of the full and the demo's look are
written there.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from stickslip_mj.apps.demo import DEMO_FPS, DEMO_LOOK
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.render.renderer import Look, Renderer
from stickslip_mj.render.replay import nearest_samples, replay_model
from stickslip_mj.render.video import video_times

SETTINGS = {
    "full (stickslip render)": Look(),
    "no reflection": Look(reflection=False),
    f"chords within {DEMO_LOOK.tolerance:g} px": Look(tolerance=DEMO_LOOK.tolerance),
    f"capsules {DEMO_LOOK.detail[0]} x {DEMO_LOOK.detail[1]}": Look(detail=DEMO_LOOK.detail),
    f"shadow map {DEMO_LOOK.shadow_size} px": Look(shadow_size=DEMO_LOOK.shadow_size),
    "the demo's look (all four)": DEMO_LOOK,
}


def main() -> None:
    """Parse the arguments, render, print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="?", default="stickslip-out/physics_favoured.npz")
    p.add_argument("--frames", type=int, default=12)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--png", default=None, metavar="DIR")
    args = p.parse_args()
    traj = Trajectory.load(args.run)
    built, _ = replay_model(traj)
    times, _ = video_times(traj, DEMO_FPS)
    idx = nearest_samples(traj, times)[np.linspace(0, len(times) - 1, args.frames).astype(int)]
    cpu = {k: 0.0 for k in SETTINGS}
    wall = dict(cpu)
    images = {}
    for _ in range(args.rounds):
        for name, look in SETTINGS.items():
            with Renderer(traj, camera="top", width=640, height=480, built=built,
                          look=look) as r:
                r.render(int(idx[0]), overlay=True)  # the first frame uploads the font
                c0, w0 = time.process_time(), time.perf_counter()
                images[name] = np.stack([r.render(int(i), overlay=True) for i in idx])
                cpu[name] += time.process_time() - c0
                wall[name] += time.perf_counter() - w0
    n = args.frames * args.rounds
    full = images["full (stickslip render)"].astype(int)
    print(f"{args.frames} frames x {args.rounds} rounds of {args.run} at 640 x 480, top camera")
    print(f"{'setting':<30}{'CPU ms/frame':>13}{'wall ms':>9}{'CPU/full':>9}{'max |d|':>9}"
          f"{'mean |d|':>10}{'px differing':>14}")
    for name in SETTINGS:
        d = np.abs(images[name].astype(int) - full)
        print(f"{name:<30}{cpu[name] / n * 1e3:>13.0f}{wall[name] / n * 1e3:>9.0f}"
              f"{cpu[name] / cpu['full (stickslip render)']:>9.2f}{d.max():>9d}"
              f"{d.mean():>10.4f}{np.mean(d.max(axis=-1) > 0):>14.2%}")
    if args.png:
        import imageio.v2 as iio

        folder = pathlib.Path(args.png)
        folder.mkdir(parents=True, exist_ok=True)
        mid = args.frames // 2
        for name, stem in (("full (stickslip render)", "frame_full"),
                           ("the demo's look (all four)", "frame_demo")):
            iio.imwrite(folder / f"{stem}.png", images[name][mid])
        print(f"frame {mid} (t = {traj.t[idx[mid]]:.2f} s): {folder}/frame_full.png, "
              f"{folder}/frame_demo.png")


if __name__ == "__main__":
    main()
