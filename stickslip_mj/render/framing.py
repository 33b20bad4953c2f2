"""Camera framing and projection of a render: the world, the view that fits a run, its pinhole.

The world to draw comes from a trajectory's meta; the free view fits the path and the world; the
projection is the one MuJoCo renders that view with (no GL needed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.trajectory import Trajectory

CAMERAS = ("top", "oblique")
MIN_SPAN = 0.04  # smallest field of view across the plate, m
ROBOT_RADIUS = 0.015  # framing margin around the path when meta['world'] gives none, m
_VIEW_DIRECTION = {"top": (90.0, -90.0), "oblique": (90.0, -36.87)}  # azimuth, elevation, deg
_FOVY = 30.0  # vertical field of view of the framed camera, deg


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
    xy = np.concatenate([t.pose[:, :2] for t in as_list(traj)])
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



def as_list(traj: Trajectory | Sequence[Trajectory]) -> list[Trajectory]:
    """One trajectory or one per robot -> the list of them."""
    return [traj] if isinstance(traj, Trajectory) else list(traj)


def scale_bar_length(span_m: float) -> float:
    """A 1-2-5 length near a fifth of ``span_m``, m."""
    target = 0.2 * span_m
    exp = math.floor(math.log10(target))
    for mant in (5, 2, 1):
        if mant * 10**exp <= target:
            return mant * 10.0**exp
    return 10.0**exp
