"""EGL offscreen rendering of trajectories: framing, projection, frames, snapshot sheets.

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
from stickslip_mj.physics.model import CHANNELS, BuiltModel, build_model
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.physics.world_scene import build_team_model

CAMERAS = ("top", "oblique")
MAX_SIZE = 4096  # largest accepted image side, px (the offscreen buffer grows to fit up to this)
MIN_SPAN = 0.04  # smallest field of view across the plate, m
ROBOT_RADIUS = 0.015  # framing margin around the path when meta['world'] gives none, m
EGL_HINT = ("install it (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri "
            "libopengl0) or run on a machine with a GPU driver that provides EGL")
LED_SITES = tuple(f"led{i}" for i in range(4))
TRAIL_RGBA = (0.05, 0.35, 1.0, 1.0)
BAR_RGBA = (0.05, 0.05, 0.05, 1.0)
OBSTACLE_RGBA = (0.55, 0.1, 0.6, 0.35)
BOUNDARY_RGBA = (0.1, 0.1, 0.1, 1.0)
_VIEW_DIRECTION = {"top": (90.0, -90.0), "oblique": (90.0, -36.87)}  # azimuth, elevation, deg
_FOVY = 30.0  # vertical field of view of the framed camera, deg
_MAX_TRAIL_SEGMENTS = 1500
_RING_SEGMENTS = 160
_GOAL_SEGMENTS = 48  # a goal ring's chords, and its cross's two strokes


class EGLUnavailableError(UserError):
    """No EGL library, or EGL cannot create an OpenGL context on this machine."""


@dataclass(frozen=True)
class World:
    """Workspace and obstacles from ``meta['world']``, all discs on the plate.

    Attributes:
        workspace: (cx, cy, r) of the workspace boundary, m, or None.
        obstacles: (k, 3) array of (cx, cy, r), m.
        robot_radius: radius of the robot's disc, m.
    """

    workspace: tuple[float, float, float] | None
    obstacles: np.ndarray
    robot_radius: float

    @staticmethod
    def from_meta(meta: dict) -> World | None:
        """Parse ``meta['world']``; None when absent.

        Raises:
            UserError: the entry is present but malformed.
        """
        w = meta.get("world")
        if w is None:
            return None
        try:
            ws = w.get("workspace")
            workspace = None if ws is None else (*map(float, ws["center"]), float(ws["radius"]))
            obs = np.array([[*map(float, o["center"]), float(o["radius"])]
                            for o in w.get("obstacles", [])], float).reshape(-1, 3)
            robot_radius = float(w.get("robot_radius", ROBOT_RADIUS))
            vals = [*(workspace or ()), *obs.ravel(), robot_radius]
            if (workspace is not None and len(workspace) != 3) or not np.all(np.isfinite(vals)):
                raise ValueError
        except (AttributeError, KeyError, TypeError, ValueError):
            raise UserError("trajectory meta 'world' is malformed: expected {'workspace': "
                            "{'center': [x, y], 'radius': r}, 'obstacles': [{'center': [x, y], "
                            "'radius': r}, ...], 'robot_radius': r} in metres") from None
        return World(workspace, obs, robot_radius)


@dataclass(frozen=True)
class CameraView:
    """A free camera: looks at ``lookat`` from ``distance`` along azimuth/elevation.

    Attributes:
        lookat: point looked at, (3,), m.
        distance: camera to lookat, m.
        azimuth: deg, MuJoCo convention (90: camera on -y looking towards +y).
        elevation: deg (-90: straight down).
        fovy: vertical field of view, deg.
    """

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float
    fovy: float = _FOVY

    def apply(self, cam: mujoco.MjvCamera) -> None:
        """Write this view into an MjvCamera (free type)."""
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation


@dataclass(frozen=True)
class Projection:
    """Pinhole projection of the rendered image, pixel (0, 0) the centre of the top-left pixel.

    Attributes:
        pos: camera position, (3,), m.
        right, up, forward: camera axes in the world, (3,) each.
        near: near plane distance, m.
        left_edge, right_edge, bottom, top: frustum edges on the near plane, m.
        width, height: image size, px.
    """

    pos: np.ndarray
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    near: float
    left_edge: float
    right_edge: float
    bottom: float
    top: float
    width: int
    height: int

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3), m -> pixel coordinates (..., 2) as (column, row), px."""
        d = np.asarray(points, float) - self.pos
        z = d @ self.forward
        xn = self.near * (d @ self.right) / z
        yn = self.near * (d @ self.up) / z
        col = (xn - self.left_edge) / (self.right_edge - self.left_edge) * self.width - 0.5
        row = (self.top - yn) / (self.top - self.bottom) * self.height - 0.5
        return np.stack([col, row], axis=-1)

    def unproject_to_plane(self, pixels: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Pixel coordinates (..., 2) -> the world points (..., 3) on the plane at height z, m."""
        px = np.asarray(pixels, float)
        xn = self.left_edge + (px[..., 0] + 0.5) / self.width * (self.right_edge - self.left_edge)
        yn = self.top - (px[..., 1] + 0.5) / self.height * (self.top - self.bottom)
        ray = (self.near * self.forward + xn[..., None] * self.right + yn[..., None] * self.up)
        s = (z - self.pos[2]) / ray[..., 2]
        return self.pos + s[..., None] * ray

    def metres_per_pixel(self, point: np.ndarray) -> float:
        """Size of one pixel at a world point, m (along the image's horizontal)."""
        depth = float((np.asarray(point, float) - self.pos) @ self.forward)
        return depth * (self.right_edge - self.left_edge) / (self.near * self.width)


def frame_camera(traj: Trajectory | Sequence[Trajectory], *, camera: str = "top",
                 width: int = 640, height: int = 480, world: World | None = None,
                 min_span: float = MIN_SPAN) -> CameraView:
    """A view that fits the path, the robot around it and the world.

    Args:
        traj: the trajectory, or one per robot (every x-y path is fitted).
        camera: "top" (straight down, image x = world x) or "oblique".
        width: image width, px (for the aspect ratio).
        height: image height, px.
        world: workspace and obstacles to include, or None.
        min_span: smallest field of view, m.

    Returns:
        The camera view.

    Raises:
        UserError: unknown camera.
    """
    if camera not in CAMERAS:
        raise UserError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")
    margin = world.robot_radius if world is not None else ROBOT_RADIUS
    xy = np.concatenate([t.pose[:, :2] for t in _as_list(traj)])
    lo = xy.min(axis=0) - margin
    hi = xy.max(axis=0) + margin
    if world is not None:
        discs = list(world.obstacles) + ([world.workspace] if world.workspace else [])
        for cx, cy, r in discs:
            lo = np.minimum(lo, [cx - r, cy - r])
            hi = np.maximum(hi, [cx + r, cy + r])
    aspect = width / height
    span = max(hi[1] - lo[1], (hi[0] - lo[0]) / aspect, min_span) * 1.08
    azimuth, elevation = _VIEW_DIRECTION[camera]
    distance = 0.5 * span / math.tan(math.radians(_FOVY) / 2)
    centre = 0.5 * (lo + hi)
    lookat_z = 0.0 if camera == "top" else 0.008
    if camera == "oblique":
        distance *= 1.1
    return CameraView((float(centre[0]), float(centre[1]), lookat_z), float(distance), azimuth,
                      elevation)


def camera_projection(model: mujoco.MjModel, view: CameraView, *, width: int, height: int
                      ) -> Projection:
    """The projection MuJoCo renders ``view`` with, at ``width`` x ``height`` px (no GL needed).

    Uses the mono camera (the average of the scene's two eye cameras) and widens the frustum to
    the image's aspect ratio as mjr_render does.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    scn = mujoco.MjvScene(model, maxgeom=model.ngeom + 10)
    cam = mujoco.MjvCamera()
    view.apply(cam)
    saved = model.vis.global_.fovy
    model.vis.global_.fovy = view.fovy
    try:
        mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, cam,
                               mujoco.mjtCatBit.mjCAT_ALL, scn)
    finally:
        model.vis.global_.fovy = saved
    gl = mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1])
    forward = np.array(gl.forward, float)
    up = np.array(gl.up, float)
    half = 0.5 * width / height * (gl.frustum_top - gl.frustum_bottom)
    if gl.frustum_width > 0:
        half = gl.frustum_width
    return Projection(pos=np.array(gl.pos, float), right=np.cross(forward, up), up=up,
                      forward=forward, near=float(gl.frustum_near),
                      left_edge=float(gl.frustum_center - half),
                      right_edge=float(gl.frustum_center + half), bottom=float(gl.frustum_bottom),
                      top=float(gl.frustum_top), width=int(width), height=int(height))


def _as_list(traj: Trajectory | Sequence[Trajectory]) -> list[Trajectory]:
    return [traj] if isinstance(traj, Trajectory) else list(traj)


# What every robot's file of one team run shares (closed_loop.team writes them): the run's
# identity, its law, scenario, clock and kind.
TEAM_KEYS = ("run", "controller", "scenario", "kind", "timestep", "record_every",
             "control_period")


def check_team(trajs: Sequence[Trajectory]) -> None:
    """Refuse trajectories that are not the robots of one team run, in order.

    Raises:
        UserError: a robot index (``meta['robot']``, ``meta['robots']``) out of place (one
            robot's file of a team given alone), sample times that differ, or files of another
            run (``TEAM_KEYS`` that differ).
    """
    n = len(trajs)
    for k, tr in enumerate(trajs):
        if tr.meta.get("robots") is not None and n == 1:
            raise UserError(f"the trajectory is robot {tr.meta.get('robot')!r} of a run of "
                            f"{tr.meta['robots']} robots; give every robot's file of that run, "
                            f"in robot order")
        if n == 1:
            return
        if tr.meta.get("robot") != k or tr.meta.get("robots") != n:
            raise UserError(f"trajectory {k + 1} of {n} is not robot {k} of a run of {n} robots "
                            f"(its meta says robot {tr.meta.get('robot')!r} of "
                            f"{tr.meta.get('robots')!r}); give every robot's file of one run, "
                            f"in robot order")
        if len(tr.t) != len(trajs[0].t) or not np.array_equal(tr.t, trajs[0].t):
            raise UserError(f"trajectory {k + 1} of {n} has other sample times than the first; "
                            f"give the files of one run")
        for key in TEAM_KEYS:
            mine, first = tr.meta.get(key), trajs[0].meta.get(key)
            if mine != first:
                raise UserError(f"trajectory {k + 1} of {n} is from another run than the first "
                                f"(its meta {key} is {str(mine)[:40]!r}, the first's "
                                f"{str(first)[:40]!r}); give the files of one run")


def replay_model(traj: Trajectory | Sequence[Trajectory]) -> tuple[BuiltModel, bool]:
    """Rebuild the model named by ``meta['preset']`` (the team's scene for several robots).

    Returns:
        The model and whether every ``meta['model_hash']`` matches the current model files.

    Raises:
        UserError: no preset in a meta, an unknown preset, or trajectories that are not one
            team run (:func:`check_team`).
    """
    trajs = _as_list(traj)
    presets = [t.meta.get("preset") for t in trajs]
    if not all(isinstance(p, str) for p in presets):
        raise UserError("trajectory meta has no 'preset'; cannot rebuild the model to replay into")
    check_team(trajs)
    if len(trajs) == 1:
        built = build_model(presets[0])
    else:
        built = build_team_model(presets, None)
    return built, all(t.meta.get("model_hash") == built.model_hash for t in trajs)


def sample_qpos(built: BuiltModel, traj: Trajectory | Sequence[Trajectory], index: int
                ) -> np.ndarray:
    """The qpos (nq,) of sample ``index`` of ``traj`` (one trajectory per robot of ``built``).

    Each platform's free joint from its pose, height and quaternion, its legs from its
    deflections; any other coordinate at the model's ``qpos0``.
    """
    q = built.model.qpos0.copy()
    for k, tr in enumerate(_as_list(traj)):
        adr = built.address(k)
        q[adr.root:adr.root + 3] = (*tr.pose[index, :2], tr.height[index])
        q[adr.root + 3:adr.root + 7] = tr.quat[index]
        q[adr.legs] = tr.leg_deflection[index, :len(CHANNELS)]
    return q


def set_qpos(built: BuiltModel, data: mujoco.MjData, qpos: np.ndarray) -> None:
    """Put a state ``qpos`` (nq,) into ``data`` and compute the kinematics (what is drawn).

    Raises:
        UserError: qpos is not the model's (nq,) vector.
    """
    q = np.asarray(qpos, float)
    if q.shape != (built.model.nq,):
        raise UserError(f"qpos must have the model's {built.model.nq} coordinates, got shape "
                        f"{q.shape}")
    data.qpos[:] = q
    mujoco.mj_kinematics(built.model, data)
    mujoco.mj_camlight(built.model, data)


def set_state(built: BuiltModel, data: mujoco.MjData, traj: Trajectory, index: int) -> None:
    """Put sample ``index`` of ``traj`` into ``data`` and compute the kinematics."""
    set_qpos(built, data, sample_qpos(built, traj, index))


def led_positions(built: BuiltModel, traj: Trajectory, index: int) -> np.ndarray:
    """World positions of the four LED sites at sample ``index``, (4, 3), m."""
    data = mujoco.MjData(built.model)
    set_state(built, data, traj, index)
    return np.array([data.site(n).xpos for n in LED_SITES])


def nearest_samples(traj: Trajectory, times: np.ndarray) -> np.ndarray:
    """Index of the recorded sample at or before each time (clipped to the record), (n,)."""
    idx = np.searchsorted(traj.t, np.asarray(times, float) + 1e-12, side="right") - 1
    return np.clip(idx, 0, len(traj) - 1)


def scale_bar_length(span_m: float) -> float:
    """A 1-2-5 length near a fifth of ``span_m``, m."""
    target = 0.2 * span_m
    exp = math.floor(math.log10(target))
    for mant in (5, 2, 1):
        if mant * 10**exp <= target:
            return mant * 10.0**exp
    return 10.0**exp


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
                 built: BuiltModel | None = None):
        check_size(width, height)
        if traj is None and (view is None or built is None):
            raise UserError("a Renderer without a trajectory needs an explicit view and model")
        self.trajs = [] if traj is None else _as_list(traj)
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
            _MAX_TRAIL_SEGMENTS + _GOAL_SEGMENTS + 2))
        self._gl = _egl_context(self.width, self.height)
        self._ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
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
        self._trail_idx = [_trail_indices(t.pose[:, :2], step=0.6 * self.line_width)
                           for t in self.trajs]
        self._colours = ([TRAIL_RGBA] if len(self.trajs) == 1 else
                         [_robot_rgba(k) for k in range(len(self.trajs))])
        self._goals = [_goal_of(t) for t in self.trajs]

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
                ang = np.linspace(0, 2 * np.pi, _GOAL_SEGMENTS - 1)
                ring = np.column_stack([gx + r * np.cos(ang), gy + r * np.sin(ang),
                                        np.full(len(ang), z)])
                for a, b in zip(ring[:-1], ring[1:], strict=True):
                    self._capsule(a, b, 0.6 * w, colour)
                c = 0.35 * r
                for dx, dy in ((c, c), (c, -c)):
                    self._capsule([gx - dx, gy - dy, z], [gx + dx, gy + dy, z], 0.8 * w, colour)
        if self.world is not None:
            if self.world.workspace is not None:
                cx, cy, r = self.world.workspace
                ang = np.linspace(0, 2 * np.pi, _RING_SEGMENTS + 1)
                ring = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang),
                                        np.full(len(ang), z)])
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


def _trail_indices(xy: np.ndarray, *, step: float) -> np.ndarray:
    """Sample indices about ``step`` apart along the path (at most _MAX_TRAIL_SEGMENTS)."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    step = max(step, arc[-1] / _MAX_TRAIL_SEGMENTS, 1e-12)
    _, first = np.unique(np.floor(arc / step), return_index=True)
    return np.asarray(first, int)


def check_size(width, height) -> None:
    """Raise UserError unless 1 <= width, height <= MAX_SIZE are integers."""
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, int | np.integer) or not 1 <= v <= MAX_SIZE:
            raise UserError(f"{name} must be an integer from 1 to {MAX_SIZE} px, got {v!r}")


def iter_frames(traj: Trajectory | Sequence[Trajectory], times: Sequence[float], *,
                camera: str = "top",
                width: int = 640, height: int = 480, view: CameraView | None = None,
                trail: bool = True, overlay: bool = False, built: BuiltModel | None = None
                ) -> Iterator[np.ndarray]:
    """Yield the image at each time (the recorded sample at or before it), (H, W, 3) uint8."""
    with Renderer(traj, camera=camera, width=width, height=height, view=view,
                  built=built) as r:
        for i in nearest_samples(r.traj, np.asarray(times, float)):
            yield r.render(int(i), trail=trail, overlay=overlay)


def render_frames(traj: Trajectory | Sequence[Trajectory], *, camera: str = "top",
                  width: int = 640, height: int = 480,
                  times: Sequence[float] | None = None, view: CameraView | None = None,
                  trail: bool = True, built: BuiltModel | None = None) -> np.ndarray:
    """Render the trajectory at ``times`` (default: every sample), (n, height, width, 3) uint8.

    Raises:
        UserError: bad camera or size; EGLUnavailableError when EGL cannot render.
    """
    times = _as_list(traj)[0].t if times is None else np.asarray(times, float)
    frames = list(iter_frames(traj, times, camera=camera, width=width, height=height, view=view,
                              trail=trail, built=built))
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
    first = _as_list(traj)[0]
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
