"""The CCD camera of Section V: the robot pose [x, y, theta] from its four LEDs, at a rate."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from scipy import ndimage

from controllers import SphereWorld, wrap_angle
from stickslip_mj.closed_loop.scenario import CAMERA_KINDS, CameraSettings
from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.trajectory import yaw_from_quat
from stickslip_mj.render.framing import CameraView
from stickslip_mj.render.renderer import Renderer, check_size
from stickslip_mj.render.replay import LED_SITES

# Measured statistics of the rendered camera at its defaults (640 x 480 px, 16 grey levels of
# noise, the 75 mm field of paper_experiment.toml, 400 poses); see docs/experiment.md for how.
MEASURED_SIGMA_XY = 2.5e-5  # m, std of the x and y errors
MEASURED_SIGMA_THETA = 4.0e-3  # rad, std of the heading error
FIELD_MARGIN = 1.02  # the image's height spans this times the workspace diameter
REDNESS_THRESHOLD = 60  # grey levels of R - max(G, B) that mark an LED pixel (see detect_leds)
SMOOTH_PX = 0.7  # px, std of the Gaussian that smooths the redness before the threshold
MIN_BLOB_PX = 3  # smaller red components are sensor noise
MAX_CANDIDATES = 8  # more red blobs than this: the picture is not trusted (dropout)
FIT_TOLERANCE = 5e-4  # m, largest RMS residual of an accepted pattern fit
LED_PLANE_OFFSET = -8e-5  # m, apparent LED centre below the lens centre (calibrated, see docs)


class Camera(Protocol):
    """What the closed loop uses: a frame period and a pose measurement."""

    period: float
    covariance: np.ndarray

    def measure(self, qpos: np.ndarray) -> np.ndarray | None:
        """Measured [x, y, theta] (3,) (m, m, rad, theta in [-pi, pi)) or None (dropout)."""
        ...


def true_pose(qpos: np.ndarray, root: int = 0) -> np.ndarray:
    """[x, y, theta] of the platform from a qpos (nq,) whose free joint starts at ``root``.

    theta is in (-pi, pi]. ``root`` is ``built.qpos_address("root")`` (0 in our model).
    """
    q = np.asarray(qpos, float)
    return np.array([q[root], q[root + 1], float(yaw_from_quat(q[root + 3:root + 7]))])


@dataclass(frozen=True)
class LedPattern:
    """The LEDs in the platform frame.

    Attributes:
        xy: LED positions in the platform's x-y, (4, 2), m, in the order led0..led3.
        z_rest: world height of the LED lenses' centres with the robot at rest, m (the plane
            the blob centroids are back-projected onto; see docs/experiment.md).
    """

    xy: np.ndarray
    z_rest: float

    @staticmethod
    def from_model(built: BuiltModel) -> LedPattern:
        """Read the pattern from the model's LED sites (by name) at the reference pose."""
        m = built.model
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        prefix = built.robots[0].prefix  # the robot's own LEDs in a scene of several
        body = d.body(prefix + "platform")
        rot = body.xmat.reshape(3, 3)
        local = np.array([rot.T @ (d.site(prefix + n).xpos - body.xpos) for n in LED_SITES])
        # The LED geoms (emissive lenses) share the sites' names; their centres are the plane.
        z = float(np.mean([d.geom(prefix + n).xpos[2] for n in LED_SITES])) + LED_PLANE_OFFSET
        return LedPattern(local[:, :2].copy(), z)


@dataclass(frozen=True)
class PatternFit:
    """A rigid fit of the LED pattern to measured points.

    Attributes:
        pose: [x, y, theta] (3,), m, m, rad.
        rms: RMS residual of the best correspondence, m.
        runner_up: RMS residual of the second-best correspondence, m.
        order: measured point index of led0..led3, (4,).
    """

    pose: np.ndarray
    rms: float
    runner_up: float
    order: tuple[int, ...]


def kabsch_2d(body: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares rigid motion world ~ R(theta) body + t of paired points (n, 2).

    Returns:
        ([x, y, theta], RMS residual in m).
    """
    cb, cw = body.mean(axis=0), world.mean(axis=0)
    b, w = body - cb, world - cw
    theta = math.atan2(float(np.sum(b[:, 0] * w[:, 1] - b[:, 1] * w[:, 0])),
                       float(np.sum(b[:, 0] * w[:, 0] + b[:, 1] * w[:, 1])))
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    t = cw - rot @ cb
    res = world - (body @ rot.T + t)
    return np.array([t[0], t[1], theta]), float(np.sqrt(np.mean(np.sum(res**2, axis=1))))


def fit_pattern(pattern_xy: np.ndarray, points: np.ndarray) -> PatternFit | None:
    """Fit the LED pattern (4, 2) to measured points (k, 2), k >= 4, over all correspondences.

    Every ordered choice of 4 of the k points is tried (24 for k = 4) and the rigid fit with the
    smallest residual wins. The pattern has no rigid symmetry, so the right correspondence has a
    residual at the level of the centroid noise and every wrong one a residual of millimetres.

    Returns:
        The best fit, or None when it is not trusted: residual above FIT_TOLERANCE, or a
        runner-up (another correspondence) within twice FIT_TOLERANCE (ambiguous).
    """
    pts = np.asarray(points, float)
    if len(pts) < 4 or len(pts) > MAX_CANDIDATES:
        return None
    fits = []
    for perm in itertools.permutations(range(len(pts)), 4):
        pose, rms = kabsch_2d(pattern_xy, pts[list(perm)])
        fits.append((rms, perm, pose))
    fits.sort(key=lambda f: f[0])
    best = fits[0]
    # The runner-up that uses a different set or order of points (all are different here).
    runner = fits[1][0] if len(fits) > 1 else math.inf
    if best[0] > FIT_TOLERANCE or runner < 2 * FIT_TOLERANCE:
        return None
    pose = best[2].copy()
    pose[2] = float(wrap_angle(pose[2]))
    return PatternFit(pose, best[0], runner, tuple(int(i) for i in best[1]))


def smoothed_redness(image: np.ndarray, smooth_px: float = SMOOTH_PX) -> np.ndarray:
    """Redness ``R - max(G, B)`` of an RGB image (H, W, 3), smoothed by a Gaussian, (H, W)."""
    im = np.asarray(image, np.float64)
    return ndimage.gaussian_filter(im[..., 0] - np.maximum(im[..., 1], im[..., 2]), smooth_px)


def detect_leds(image: np.ndarray, *, threshold: float = REDNESS_THRESHOLD,
                min_px: int = MIN_BLOB_PX, smooth_px: float = SMOOTH_PX) -> np.ndarray:
    """Centroids (column, row) of the red LED blobs in an RGB image (H, W, 3), (k, 2), px.

    Redness ``R - max(G, B)`` is about 110 grey levels on an LED, at most ~30 on the brass and
    negative on the glass; it is smoothed by a Gaussian of std ``smooth_px``, pixels above
    ``threshold`` are labelled (8-connected) and components of fewer than ``min_px`` pixels
    dropped. Each centroid is weighted by the redness above ``threshold / 2`` over the component
    grown by one pixel, which keeps the antialiased rim and so gives sub-pixel positions.
    """
    red = smoothed_redness(image, smooth_px)
    lab, k = ndimage.label(red > threshold, structure=np.ones((3, 3)))
    if k == 0:
        return np.zeros((0, 2))
    sizes = ndimage.sum_labels(np.ones_like(red), lab, np.arange(1, k + 1))
    keep = np.flatnonzero(sizes >= min_px) + 1
    if len(keep) == 0:
        return np.zeros((0, 2))
    grown = ndimage.grey_dilation(np.where(np.isin(lab, keep), lab, 0), size=(3, 3))
    weight = np.clip(red - 0.5 * threshold, 0.0, None)
    rows_cols = ndimage.center_of_mass(weight, grown, keep)
    return np.array([(c, r) for r, c in rows_cols], float).reshape(-1, 2)


def workspace_view(center: tuple[float, float], radius: float, *, width: int, height: int
                   ) -> CameraView:
    """The fixed top-down view whose image inscribes the disc (center, radius) with a 2 % margin."""
    span = 2.0 * radius * FIELD_MARGIN / min(1.0, width / height)
    fovy = CameraView((0.0, 0.0, 0.0), 1.0, 90.0, -90.0).fovy
    distance = 0.5 * span / math.tan(math.radians(fovy) / 2)
    return CameraView((float(center[0]), float(center[1]), 0.0), distance, 90.0, -90.0)


class AnalyticCamera:
    """The true pose plus seeded Gaussian noise (sigma_xy on x and y, sigma_theta on theta).

    Args:
        rate: frame rate, Hz.
        sigma_xy: std of the x and y errors, m.
        sigma_theta: std of the heading error, rad.
        seed: seed of the noise (numpy Generator).
        root: qpos address of the free joint (``built.qpos_address("root")``).
    """

    def __init__(self, *, rate: float = 25.0, sigma_xy: float = MEASURED_SIGMA_XY,
                 sigma_theta: float = MEASURED_SIGMA_THETA, seed: int = 0, root: int = 0):
        self.root = int(root)
        self.period = 1.0 / float(rate)
        self.sigma = np.array([sigma_xy, sigma_xy, sigma_theta], float)
        self.covariance = np.diag(self.sigma**2)
        self._rng = np.random.default_rng(seed)

    def measure(self, qpos: np.ndarray) -> np.ndarray:
        """Measured [x, y, theta] (3,) of the robot at ``qpos`` (nq,)."""
        return self.measure_pose(true_pose(qpos, self.root))

    def measure_pose(self, pose: np.ndarray) -> np.ndarray:
        """Measured [x, y, theta] (3,) of a true pose (3,) (for kinematic runs)."""
        z = np.asarray(pose, float).reshape(3) + self.sigma * self._rng.standard_normal(3)
        z[2] = float(wrap_angle(z[2]))
        return z


class RenderedCamera:
    """A top-down CCD: EGL image at a fixed framing, sensor noise, LED blobs, pattern fit.

    Args:
        built: the model; the camera renders a private copy (shadows off, render.py's dimmed
            lights), so the caller's model is left as it is.
        view: the fixed camera view (see :func:`workspace_view`).
        width, height: image size, px.
        rate: frame rate, Hz.
        pixel_noise: std of the Gaussian noise added to each channel, grey levels (0-255).
        seed: seed of the noise (numpy Generator).
        sigma_xy, sigma_theta: the measurement std the estimator should assume, m and rad
            (defaults: this camera's measured values at its default settings).
        blur: px, std of the optics' Gaussian point spread function, applied to the rendered
            picture before the sensor noise (0: none). The LED detector then smooths with the
            blurred spot's width, ``hypot(SMOOTH_PX, blur)``, and keeps its threshold at the
            same share of the LED's peak redness as without blur (:meth:`_blurred_threshold`).

    Raises:
        EGLUnavailableError: EGL cannot create an OpenGL context here.
        UserError: bad image size or blur.
    """

    def __init__(self, built: BuiltModel, view: CameraView, *, width: int = 640,
                 height: int = 480, rate: float = 25.0, pixel_noise: float = 8.0, seed: int = 0,
                 sigma_xy: float = MEASURED_SIGMA_XY, sigma_theta: float = MEASURED_SIGMA_THETA,
                 blur: float = 0.0):
        check_size(width, height)
        if not (math.isfinite(blur) and blur >= 0):
            raise UserError(f"camera blur must be a finite number >= 0 px, got {blur!r}")
        self.built = built
        self.period = 1.0 / float(rate)
        self.pixel_noise = float(pixel_noise)
        self.blur = float(blur)
        self.covariance = np.diag(np.array([sigma_xy, sigma_xy, sigma_theta], float) ** 2)
        self.pattern = LedPattern.from_model(built)
        model = copy.deepcopy(built.model)
        model.light_castshadow[:] = 0  # a shadow map is 4096^2 px of work per frame, and unneeded
        own = dataclasses.replace(built, model=model)
        self._renderer = Renderer(None, view=view, width=width, height=height, built=own)
        self.projection = self._renderer.projection
        self.view = view
        self._rng = np.random.default_rng(seed)
        self.last_image: np.ndarray | None = None
        self.smooth_px = math.hypot(SMOOTH_PX, self.blur) if self.blur > 0 else SMOOTH_PX
        self.threshold = self._blurred_threshold() if self.blur > 0 else REDNESS_THRESHOLD

    def _optics(self, qpos: np.ndarray) -> np.ndarray:
        """The picture at ``qpos`` before the sensor: rendered, then blurred (float if blurred)."""
        clean = self._renderer.render_state(qpos)
        if self.blur > 0:
            return ndimage.gaussian_filter(clean.astype(np.float64), (self.blur, self.blur, 0))
        return clean

    def _blurred_threshold(self) -> float:
        """REDNESS_THRESHOLD scaled by the blur's loss of LED peak redness.

        Measured once on a noise-free picture of the robot at rest at the centre of the view
        (a calibration frame): the peak smoothed redness with the blur and the detector's wider
        smoothing over the peak without either.
        """
        q = self._renderer.model.qpos0.copy()
        root = self.built.qpos_address("root")
        q[root:root + 2] = self.view.lookat[:2]
        sharp = self._renderer.render_state(q)
        blurred = self._optics(q)
        return REDNESS_THRESHOLD * float(smoothed_redness(blurred, self.smooth_px).max()
                                         / smoothed_redness(sharp, SMOOTH_PX).max())

    def image(self, qpos: np.ndarray) -> np.ndarray:
        """The noisy picture of the robot at ``qpos`` (nq,), (height, width, 3) uint8."""
        clean = self._optics(qpos)
        if self.pixel_noise > 0:
            noisy = clean + self.pixel_noise * self._rng.standard_normal(clean.shape)
            return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        if self.blur > 0:
            return np.clip(np.rint(clean), 0, 255).astype(np.uint8)
        return clean

    def locate(self, image: np.ndarray) -> PatternFit | None:
        """The pattern fit in a picture, or None (fewer than 4 LEDs, too many, ambiguous)."""
        px = detect_leds(image, threshold=self.threshold, smooth_px=self.smooth_px)
        if not 4 <= len(px) <= MAX_CANDIDATES:
            return None
        pts = self.projection.unproject_to_plane(px, z=self.pattern.z_rest)[:, :2]
        return fit_pattern(self.pattern.xy, pts)

    def measure(self, qpos: np.ndarray) -> np.ndarray | None:
        """Measured [x, y, theta] (3,) of the robot at ``qpos`` (nq,), or None (dropout)."""
        img = self.image(qpos)
        self.last_image = img
        fit = self.locate(img)
        return None if fit is None else fit.pose

    def close(self) -> None:
        """Free the GL resources."""
        self._renderer.close()

    def __enter__(self) -> RenderedCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def find_pattern(pattern_xy: np.ndarray, points: np.ndarray) -> PatternFit | None:
    """Find one robot's LED pattern among the LEDs of several robots, (k, 2) points, m.

    Every set of 4 points no wider than the pattern (plus 1 mm) is fitted
    (:func:`fit_pattern`); the pattern is found when exactly one set fits within FIT_TOLERANCE.
    The robots' patterns differ (physics.world_scene.led3_position), so another robot's LEDs do
    not fit.

    Returns:
        The fit, or None (no set fits, or two do).
    """
    pts = np.asarray(points, float)
    span = float(np.max(np.linalg.norm(pattern_xy[:, None] - pattern_xy[None], axis=-1))) + 1e-3
    far = np.linalg.norm(pts[:, None] - pts[None], axis=-1) > span
    found = []
    for subset in itertools.combinations(range(len(pts)), 4):
        if far[np.ix_(subset, subset)].any():
            continue
        fit = fit_pattern(pattern_xy, pts[list(subset)])
        if fit is not None:
            found.append(fit)
    return found[0] if len(found) == 1 else None


# A robot's LEDs are within 7 mm of its centre, and between frames (40 ms at 25 Hz) it moves at
# most u_max x 40 ms, about 1 mm; the nearest LED of another robot is at least 26 mm (two
# platform radii) - 7 mm = 19 mm away. The LEDs within this distance of where a robot was last
# seen are its own.
TEAM_GATE = 0.010  # m


class TeamFrames:
    """One top camera over a scene of several robots: one picture per instant, shared by all.

    Args:
        camera: a :class:`RenderedCamera` of the whole scene (its noise, blur and framing).
    """

    def __init__(self, camera: RenderedCamera):
        self.camera = camera
        self.period = camera.period
        self.covariance = camera.covariance
        self._key: bytes | None = None
        self._points = np.zeros((0, 2))

    def points(self, qpos: np.ndarray) -> np.ndarray:
        """The LED blobs on the LED plane, world x-y, (k, 2), m (one picture per state)."""
        q = np.ascontiguousarray(qpos, float)
        key = q.tobytes()
        if key != self._key:
            cam = self.camera
            img = cam.last_image = cam.image(q)
            px = detect_leds(img, threshold=cam.threshold, smooth_px=cam.smooth_px)
            plane = cam.pattern.z_rest
            self._points = (cam.projection.unproject_to_plane(px, z=plane)[:, :2] if len(px)
                            else np.zeros((0, 2)))
            self._key = key
        return self._points

    def close(self) -> None:
        """Free the GL resources."""
        self.camera.close()


class TeamMember:
    """One robot seen through the shared camera: its own pattern among every robot's LEDs.

    Near where it was last seen (TEAM_GATE) its pattern is fitted to the LEDs there
    (:func:`fit_pattern`); at the first frame, or when none fit there, it is searched for among
    all of them (:func:`find_pattern`).

    Args:
        frames: the shared camera.
        pattern: this robot's LEDs (:meth:`LedPattern.from_model` of its robot view).
    """

    def __init__(self, frames: TeamFrames, pattern: LedPattern):
        self.frames = frames
        self.pattern = pattern
        self.period = frames.period
        self.covariance = frames.covariance
        self._last: np.ndarray | None = None

    def measure(self, qpos: np.ndarray) -> np.ndarray | None:
        """Measured [x, y, theta] (3,) of this robot in the scene at ``qpos``, or None."""
        pts = self.frames.points(qpos)
        fit = None
        if self._last is not None:
            near = pts[np.linalg.norm(pts - self._last, axis=1) < TEAM_GATE]
            fit = fit_pattern(self.pattern.xy, near)
        if fit is None:
            fit = find_pattern(self.pattern.xy, pts)
        if fit is None:
            return None
        self._last = fit.pose[:2].copy()
        return fit.pose


def team_cameras(settings: CameraSettings, built: BuiltModel, world: SphereWorld
                 ) -> list[AnalyticCamera | TeamMember | None]:
    """One camera per robot of a scene of several robots, from the ``[camera]`` table.

    "analytic": one per robot, each measuring its own robot with its own seeded noise (seed +
    robot index); "rendered": one shared picture (:class:`TeamFrames`) and one
    :class:`TeamMember` per robot; "none": None each.
    """
    n = len(built.robots)
    if settings.kind == "rendered":
        shared = make_camera(settings, built, world)
        frames = TeamFrames(shared)
        return [TeamMember(frames, LedPattern.from_model(built.robot_view(i))) for i in range(n)]
    return [make_camera(dataclasses.replace(settings, seed=settings.seed + i),
                        built.robot_view(i), world) for i in range(n)]


def make_camera(settings: CameraSettings, built: BuiltModel, world: SphereWorld
                ) -> AnalyticCamera | RenderedCamera | None:
    """The camera of a scenario's ``[camera]`` table.

    Args:
        settings: the camera settings (kind, rate, width, height, pixel_noise, blur, sigma_xy,
            sigma_theta, seed).
        built: the model simulated.
        world: the scenario's ``controllers.SphereWorld``; the rendered camera's fixed framing
            inscribes its workspace disc in the image.

    Returns:
        The camera, or None for kind "none".

    Raises:
        UserError: unknown kind; EGLUnavailableError for "rendered" without EGL.
    """
    kind = settings.kind
    if kind == "none":
        return None
    if kind == "analytic":
        return AnalyticCamera(rate=settings.rate, sigma_xy=settings.sigma_xy,
                              sigma_theta=settings.sigma_theta, seed=settings.seed,
                              root=built.qpos_address("root"))
    if kind == "rendered":
        ws = world.workspace
        view = workspace_view(tuple(ws.center), ws.radius, width=settings.width,
                              height=settings.height)
        return RenderedCamera(built, view, width=settings.width, height=settings.height,
                              rate=settings.rate, pixel_noise=settings.pixel_noise,
                              seed=settings.seed, sigma_xy=settings.sigma_xy,
                              sigma_theta=settings.sigma_theta, blur=settings.blur)
    raise UserError(f"camera kind must be one of {', '.join(CAMERA_KINDS)}, got {kind!r}")
