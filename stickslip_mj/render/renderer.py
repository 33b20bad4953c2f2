"""EGL offscreen rendering of trajectories: the renderer, frames, snapshot sheets.

A run of one robot is one Trajectory; a run of several robots in one scene
(stickslip_mj.closed_loop.team) is one Trajectory per robot, replayed together into the team's
scene, each robot with its trail in its own colour. Every robot's goal (``meta['goal']``) is
marked by a ring of its disc's radius and a cross.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.render.framing import (
    ROBOT_RADIUS,
    CameraView,
    Projection,
    World,
    as_list,
    camera_projection,
    frame_camera,
    scale_bar_length,
)
from stickslip_mj.render.polyline import MAX_SEGMENTS, arc_indices, chord_indices, ring_chords
from stickslip_mj.render.replay import (
    nearest_samples,
    replay_model,
    sample_qpos,
    set_qpos,
)

MAX_SIZE = 4096  # largest accepted image side, px (the offscreen buffer grows to fit up to this)
EGL_HINT = ("install it (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri "
            "libopengl0) or run on a machine with a GPU driver that provides EGL")
TRAIL_RGBA = (0.05, 0.35, 1.0, 1.0)
BAR_RGBA = (0.05, 0.05, 0.05, 1.0)
OBSTACLE_RGBA = (0.55, 0.1, 0.6, 0.35)
BOUNDARY_RGBA = (0.1, 0.1, 0.1, 1.0)
_RING_SEGMENTS = 160
_GOAL_SEGMENTS = 48  # a goal ring's chords, and its cross's two strokes


class EGLUnavailableError(UserError):
    """No EGL library, or EGL cannot create an OpenGL context on this machine."""


@dataclass(frozen=True)
class Look:
    """How much a frame draws beyond the scene: the defaults are ``stickslip render``'s.

    A lighter look costs less on a software rasteriser (Mesa llvmpipe), where a frame's time
    goes into the triangles of the trail's and the rings' capsules, drawn three times (the
    shadow map, the plate's reflection, the image). ``benchmarks/demo_video.py`` measures what
    each field saves and how far the image moves.

    Attributes:
        reflection: draw the plate's mirror image (reflectance 0.05: a faint ghost of the robot
            beside it, seen from the top).
        tolerance: 0: the trail keeps a sample every 0.9 px of arc (at most 1500 capsules), the
            workspace ring 160 chords, a goal ring 47; > 0: the fewest capsules whose chords
            stay within this many pixels of the path and of the circles (render.polyline).
        detail: (slices, stacks) of the capsules' and spheres' meshes, or None for the model's
            (MuJoCo's default 28 x 16); the robot's meshes are not affected.
        shadow_size: side of the light's shadow map, px, or None for the model's (4096).
    """

    reflection: bool = True
    tolerance: float = 0.0
    detail: tuple[int, int] | None = None
    shadow_size: int | None = None

    def __post_init__(self):
        if not (math.isfinite(self.tolerance) and 0.0 <= self.tolerance <= 10.0):
            raise UserError(f"look tolerance must be from 0 to 10 px, got {self.tolerance!r}")
        if self.detail is not None and not (len(self.detail) == 2 and 3 <= self.detail[0] <= 100
                                            and 2 <= self.detail[1] <= 100):
            raise UserError(f"look detail must be (slices 3..100, stacks 2..100), got "
                            f"{self.detail!r}")
        if self.shadow_size is not None and not 64 <= self.shadow_size <= 16384:
            raise UserError(f"look shadow_size must be from 64 to 16384 px, got "
                            f"{self.shadow_size!r}")


def _egl_context(width: int, height: int):
    """An EGL GLContext, made current.

    mujoco chooses the backend of ``mujoco.Renderer``/``mujoco.GLContext`` from MUJOCO_GL when
    ``import mujoco`` runs, which happens before this module is imported; so EGL is asked for
    here explicitly, whatever MUJOCO_GL says.
    """
    try:
        from mujoco import egl
        ctx = egl.GLContext(width, height)
        ctx.make_current()
    except Exception as exc:  # noqa: BLE001 - ImportError, OSError, RuntimeError, OpenGL errors
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise EGLUnavailableError(f"EGL is unavailable ({reason[:160]}); {EGL_HINT}") from None
    return ctx


class Renderer:
    """Offscreen EGL renderer of a model's states, with the world, a trail and a scale bar.

    :meth:`render_state` draws any state (qpos); :meth:`render` replays a trajectory's sample
    through it, with the path so far.

    Args:
        traj: the trajectory to replay, or one per robot of a team run (replayed together), or
            None to render states only (then ``view`` and ``built`` are needed).
        camera: "top" or "oblique" (framed by :func:`frame_camera`), ignored when ``view`` is set.
        width, height: image size, px (1..MAX_SIZE).
        view: an explicit camera view.
        built: the model to replay into (default: rebuilt from the meta).

    Raises:
        UserError: bad size or camera, or no trajectory and no view or model.
    """

    def __init__(self, traj: Trajectory | Sequence[Trajectory] | None, *, camera: str = "top",
                 width: int = 640, height: int = 480, view: CameraView | None = None,
                 built: BuiltModel | None = None, look: Look = Look()):
        check_size(width, height)
        self.look = look
        if traj is None and (view is None or built is None):
            raise UserError("a Renderer without a trajectory needs an explicit view and model")
        self.trajs = [] if traj is None else as_list(traj)
        self.traj = self.trajs[0] if self.trajs else None
        self.built, self.hash_matches = ((built, True) if built is not None
                                         else replay_model(self.trajs))
        self.world = World.from_meta(self.traj.meta) if self.traj is not None else None
        self.view = view or frame_camera(self.trajs, camera=camera, width=width, height=height,
                                         world=self.world)
        self.width, self.height = int(width), int(height)
        m = self.model = self.built.model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, self.height)
        m.vis.global_.fovy = self.view.fovy
        # Dimmer than the scene's lights (which saturate the plate and the brass seen from the
        # top), so that the emissive LEDs stand out red against the brass.
        m.vis.headlight.ambient[:] = 0.2
        m.vis.headlight.diffuse[:] = 0.15
        m.vis.headlight.specular[:] = 0.0
        m.light_diffuse[:] = 0.4
        m.light_specular[:] = 0.05
        self.projection = camera_projection(m, self.view, width=width, height=height)
        self.data = mujoco.MjData(m)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[3] = 1  # the plate and the feet
        self.option.sitegroup[:] = 0
        self.camera = mujoco.MjvCamera()
        self.view.apply(self.camera)
        robots = max(1, len(self.trajs))
        self.scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 400 + robots * (
            MAX_SEGMENTS + _GOAL_SEGMENTS + 2))
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = look.reflection
        self._gl = _egl_context(self.width, self.height)
        q = m.vis.quality
        kept = (q.numslices, q.numstacks, q.shadowsize)
        # Read when the context is made: the model is put back as it was.
        q.numslices, q.numstacks = look.detail or kept[:2]
        q.shadowsize = look.shadow_size or kept[2]
        try:
            self._ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            q.numslices, q.numstacks, q.shadowsize = kept
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._buf = np.empty((self.height, self.width, 3), np.uint8)
        centre = np.array(self.view.lookat[:2] + (0.0,))
        span = self.projection.metres_per_pixel(centre) * self.width
        self.line_width = self.projection.metres_per_pixel(centre) * 1.5  # capsule radius, m
        self.bar_length = scale_bar_length(span)
        start = self.projection.unproject_to_plane(
            np.array([0.05 * self.width, 0.86 * self.height]), z=self.line_width)
        self.bar = np.array([start, start + [self.bar_length, 0.0, 0.0]])
        self._trail_idx = [self._trail_samples(t) for t in self.trajs]
        self._colours = ([TRAIL_RGBA] if len(self.trajs) == 1 else
                         [_robot_rgba(k) for k in range(len(self.trajs))])
        self._goals = [_goal_of(t) for t in self.trajs]

    def _trail_samples(self, traj: Trajectory) -> np.ndarray:
        """The samples of ``traj`` its trail joins (render.polyline)."""
        if self.look.tolerance == 0.0:
            return arc_indices(traj.pose[:, :2], step=0.6 * self.line_width)
        xyz = np.column_stack([traj.pose[:, :2], np.full(len(traj), self.line_width)])
        return chord_indices(self.projection.project(xyz), tolerance=self.look.tolerance)

    def _ring(self, cx: float, cy: float, r: float, chords: int) -> np.ndarray:
        """The chords' end points of a circle on the plate, (n + 1, 3), m (the look's count)."""
        if self.look.tolerance > 0.0:
            r_px = r / self.projection.metres_per_pixel(np.array([cx, cy, 0.0]))
            chords = ring_chords(r_px, tolerance=self.look.tolerance, most=chords)
        ang = np.linspace(0, 2 * np.pi, chords + 1)
        return np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang),
                                np.full(len(ang), self.line_width)])

    def set_state(self, qpos: np.ndarray) -> None:
        """Put the state ``qpos`` (the model's (nq,) vector) into the renderer's data."""
        set_qpos(self.built, self.data, qpos)

    def render_state(self, qpos: np.ndarray, *, overlay: bool = False) -> np.ndarray:
        """Image of the model at state ``qpos`` (nq,), (height, width, 3) uint8, top row first.

        Without a trail; the world (from the trajectory's meta, if any) and the scale bar are
        drawn, and with ``overlay`` the scale bar's length is written.
        """
        self.set_state(qpos)
        return self._draw(-1, overlay=overlay)

    def render(self, index: int, *, trail: bool = True, overlay: bool = False) -> np.ndarray:
        """Image of sample ``index`` of the trajectory, (height, width, 3) uint8, top row first.

        With ``trail`` the path up to the sample is drawn; with ``overlay`` the scale bar's
        length and the sample's time are written.
        """
        if self.traj is None:
            raise UserError("this Renderer has no trajectory: use render_state(qpos)")
        self.set_state(sample_qpos(self.built, self.trajs, index))
        return self._draw(index if trail else -1, overlay=overlay,
                          time=float(self.traj.t[index]))

    def _draw(self, upto: int, *, overlay: bool, time: float | None = None) -> np.ndarray:
        """Render the state in ``self.data``, the trail up to sample ``upto`` (-1: none)."""
        mujoco.mjv_updateScene(self.model, self.data, self.option, None, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        self._decorate(upto)
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._ctx)
        if overlay:
            label = f"{self.bar_length * 1e3:g} mm"
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
                               self._rect, label, "", self._ctx)
            if time is not None:
                mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                                   self._rect, f"t = {time:.4g} s", "", self._ctx)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._ctx)
        return np.flipud(self._buf).copy()

    def _decorate(self, upto: int) -> None:
        w = self.line_width
        z = w  # capsules resting on the plate
        for k, tr in enumerate(self.trajs):
            colour = self._colours[k]
            if upto >= 0:
                idx = self._trail_idx[k][self._trail_idx[k] <= upto]
                pts = np.column_stack([tr.pose[idx, :2], np.full(len(idx), z)])
                pts = np.vstack([pts, [*tr.pose[upto, :2], z]])
                for a, b in zip(pts[:-1], pts[1:], strict=True):
                    if np.any(a != b):
                        self._capsule(a, b, w, colour)
            if self._goals[k] is not None:
                (gx, gy), r = self._goals[k]
                ring = self._ring(gx, gy, r, _GOAL_SEGMENTS - 2)
                for a, b in zip(ring[:-1], ring[1:], strict=True):
                    self._capsule(a, b, 0.6 * w, colour)
                c = 0.35 * r
                for dx, dy in ((c, c), (c, -c)):
                    self._capsule([gx - dx, gy - dy, z], [gx + dx, gy + dy, z], 0.8 * w, colour)
        if self.world is not None:
            if self.world.workspace is not None:
                cx, cy, r = self.world.workspace
                ring = self._ring(cx, cy, r, _RING_SEGMENTS)
                for a, b in zip(ring[:-1], ring[1:], strict=True):
                    self._capsule(a, b, 0.7 * w, BOUNDARY_RGBA)
            for cx, cy, r in self.world.obstacles:
                self._geom(mujoco.mjtGeom.mjGEOM_CYLINDER, [r, 0.0005, 0], [cx, cy, 0.0005],
                           OBSTACLE_RGBA)
        self._capsule(self.bar[0], self.bar[1], 1.3 * w, BAR_RGBA)

    def _slot(self) -> mujoco.MjvGeom | None:
        if self.scene.ngeom >= self.scene.maxgeom:
            return None
        g = self.scene.geoms[self.scene.ngeom]
        self.scene.ngeom += 1
        return g

    def _geom(self, kind, size, pos, rgba) -> None:
        g = self._slot()
        if g is not None:
            mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                                np.eye(3).ravel(), np.asarray(rgba, np.float32))

    def _capsule(self, a, b, width, rgba) -> None:
        g = self._slot()
        if g is None:
            return
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.asarray(a, float),
                             np.asarray(b, float))
        g.emission = 0.6

    def close(self) -> None:
        """Free the GL resources."""
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None
            self._gl.free()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _robot_rgba(k: int) -> tuple[float, ...]:
    """Robot ``k``'s trail colour: its colour in the figures (figures.navigation)."""
    from matplotlib.colors import to_rgba

    from stickslip_mj.figures.navigation import robot_colour

    return to_rgba(robot_colour(k))


def _goal_of(traj: Trajectory) -> tuple[tuple[float, float], float] | None:
    """The goal's x-y and the robot disc's radius from the meta, or None when it has no goal.

    Raises:
        UserError: a goal that is not 2 or 3 finite numbers.
    """
    goal = traj.meta.get("goal")
    if goal is None:
        return None
    try:
        g = np.asarray(goal, float).reshape(-1)
        if g.size not in (2, 3) or not np.all(np.isfinite(g)):
            raise ValueError
    except (TypeError, ValueError):
        raise UserError(f"trajectory meta 'goal' {goal!r} is malformed: expected [x, y, theta] "
                        f"in metres and radians") from None
    world = World.from_meta(traj.meta)
    radius = world.robot_radius if world is not None else ROBOT_RADIUS
    return (float(g[0]), float(g[1])), radius


def check_size(width, height) -> None:
    """Raise UserError unless 1 <= width, height <= MAX_SIZE are integers."""
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, int | np.integer) or not 1 <= v <= MAX_SIZE:
            raise UserError(f"{name} must be an integer from 1 to {MAX_SIZE} px, got {v!r}")


def iter_frames(traj: Trajectory | Sequence[Trajectory], times: Sequence[float], *,
                camera: str = "top",
                width: int = 640, height: int = 480, view: CameraView | None = None,
                trail: bool = True, overlay: bool = False, built: BuiltModel | None = None,
                look: Look = Look()) -> Iterator[np.ndarray]:
    """Yield the image at each time (the recorded sample at or before it), (H, W, 3) uint8."""
    with Renderer(traj, camera=camera, width=width, height=height, view=view,
                  built=built, look=look) as r:
        for i in nearest_samples(r.traj, np.asarray(times, float)):
            yield r.render(int(i), trail=trail, overlay=overlay)


def render_frames(traj: Trajectory | Sequence[Trajectory], *, camera: str = "top",
                  width: int = 640, height: int = 480,
                  times: Sequence[float] | None = None, view: CameraView | None = None,
                  trail: bool = True, built: BuiltModel | None = None, look: Look = Look()
                  ) -> np.ndarray:
    """Render the trajectory at ``times`` (default: every sample), (n, height, width, 3) uint8.

    Raises:
        UserError: bad camera or size; EGLUnavailableError when EGL cannot render.
    """
    times = as_list(traj)[0].t if times is None else np.asarray(times, float)
    frames = list(iter_frames(traj, times, camera=camera, width=width, height=height, view=view,
                              trail=trail, built=built, look=look))
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8)


@dataclass(frozen=True)
class Snapshots:
    """Images of a few instants for a sheet like the paper's Fig. 10.

    Attributes:
        images: (k, H, W, 3) uint8.
        times: (k,), s.
        projection: the camera's projection.
        bar: scale bar end points, (2, 3), m; bar_length: its length, m.
    """

    images: np.ndarray
    times: np.ndarray
    projection: Projection
    bar: np.ndarray
    bar_length: float


def snapshots(traj: Trajectory | Sequence[Trajectory], *, panels: int = 4, camera: str = "top",
              width: int = 640, height: int = 480, built: BuiltModel | None = None
              ) -> Snapshots:
    """Render ``panels`` instants evenly spread from the first to the last sample."""
    if panels < 1:
        raise UserError(f"panels must be >= 1, got {panels}")
    first = as_list(traj)[0]
    idx = np.unique(np.round(np.linspace(0, len(first) - 1, panels)).astype(int))
    with Renderer(traj, camera=camera, width=width, height=height, built=built) as r:
        images = np.stack([r.render(int(i)) for i in idx])
        return Snapshots(images, first.t[idx], r.projection, r.bar, r.bar_length)


def snapshot_sheet(snaps: Snapshots, *, title: str | None = None):
    """A matplotlib Figure of the snapshots with their times and the scale bar's label."""
    from matplotlib.figure import Figure

    k = len(snaps.images)
    cols = min(k, 2)
    rows = math.ceil(k / cols)
    h, w = snaps.images.shape[1:3]
    fig = Figure(figsize=(4.0 * cols, 4.0 * cols * rows * h / w / cols + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    bar_px = snaps.projection.project(snaps.bar)
    for n, ax in enumerate(axes.ravel()):
        ax.set_axis_off()
        if n >= k:
            continue
        ax.imshow(snaps.images[n])
        ax.set_title(f"({chr(ord('a') + n)}.) t = {snaps.times[n]:.4g} s", fontsize=9)
        ax.text(bar_px[:, 0].mean(), bar_px[:, 1].mean() - 0.03 * h,
                f"{snaps.bar_length * 1e3:g} mm", ha="center", va="bottom", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
