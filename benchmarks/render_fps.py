"""Frames per second of EGL offscreen rendering (top, oblique) and the replay cost.

``python benchmarks/render_fps.py [WIDTHxHEIGHT ...]`` (default 640x480 and 64x48): one table per
size, so that what scales with the pixels (rasterising) stands apart from what does not (the
scene update, the trail segments, the overlay's font upload, reading the pixels back).
"""

from __future__ import annotations

import sys
import time

import mujoco

from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.render.renderer import Renderer
from stickslip_mj.render.replay import set_state

SIZES, FRAMES = ((640, 480), (64, 48)), 200


def _per_call(fn, n: int) -> float:
    fn(0)
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - t0) / n


def main(sizes=SIZES) -> None:
    """Print a table per size: per-frame time of replay (mj_forward, kinematics) and render."""
    for width, height in sizes:
        table(width, height)


def table(width: int, height: int) -> None:
    """One table: per-frame time of replay (mj_forward and the kinematics used) and render."""
    built = build_model("as-built")
    traj = run_open_loop(built, {Axis.X: AxisCommand.stepping(1200, 150, +1)}, 0.02,
                         record_every=20)[0]
    n = len(traj)
    m, d = built.model, mujoco.MjData(built.model)
    root = built.qpos_address("root")

    def forward(i: int) -> None:
        d.qpos[root:root + 3] = (*traj.pose[i % n, :2], traj.height[i % n])
        d.qpos[root + 3:root + 7] = traj.quat[i % n]
        mujoco.mj_forward(m, d)

    rows = [("mj_forward replay", _per_call(forward, FRAMES)),
            ("set_state (mj_kinematics + mj_camlight)",
             _per_call(lambda i: set_state(built, d, traj, i % n), FRAMES))]
    gl = "unknown"
    for camera in ("top", "oblique"):
        with Renderer(traj, camera=camera, width=width, height=height, built=built) as r:
            gl = _gl_renderer()
            rows.append((f"render {camera}, no trail", _per_call(
                lambda i, r=r: r.render(i % n, trail=False), FRAMES)))
            rows.append((f"render {camera}, trail + overlay", _per_call(
                lambda i, r=r: r.render(i % n, overlay=True), FRAMES)))
    print(f"EGL offscreen rendering at {width}x{height}, {FRAMES} frames each, "
          f"GL renderer: {gl}")
    print(f"{'step':<42}{'ms/frame':>10}{'frames/s':>10}")
    for name, sec in rows:
        print(f"{name:<42}{sec * 1e3:>10.3f}{1 / sec:>10.1f}")



def _gl_renderer() -> str:
    try:
        from OpenGL import GL

        return GL.glGetString(GL.GL_RENDERER).decode()
    except Exception:  # noqa: BLE001 - only informative
        return "unknown"


if __name__ == "__main__":
    main([tuple(int(v) for v in a.split("x")) for a in sys.argv[1:]] or SIZES)
