"""The CCD camera: rendered pose error statistics, LED correspondence, dropouts, settings."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import ScenarioError
from stickslip_mj.closed_loop import camera as C
from stickslip_mj.closed_loop.scenario import load_scenario, scenario_from_dict
from stickslip_mj.physics.trajectory import quat_from_yaw
from stickslip_mj.render.renderer import EGLUnavailableError

EXPERIMENT = "scenarios/paper_experiment.toml"
N_POSES = 60


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(EXPERIMENT)


@pytest.fixture(scope="module")
def cam(as_built, scenario):
    """The experiment's rendered camera; skips where EGL cannot make a context."""
    try:
        camera = C.make_camera(scenario.camera, as_built, scenario.world)
    except EGLUnavailableError as exc:
        pytest.skip(f"EGL cannot create an OpenGL context here: {exc}")
    yield camera
    camera.close()


def qpos_at(built, x: float, y: float, theta: float) -> np.ndarray:
    q = built.model.qpos0.copy()
    r = built.qpos_address("root")
    q[r:r + 2] = x, y
    q[r + 3:r + 7] = quat_from_yaw(theta)
    return q


def random_poses(scenario, n: int, seed: int) -> np.ndarray:
    """Poses uniform over the robot's free disc in the workspace (obstacle ignored: the camera
    does not see it), headings uniform, (n, 3)."""
    rng = np.random.default_rng(seed)
    ws = scenario.world.workspace
    rho = (ws.radius - scenario.world.robot_radius) * np.sqrt(rng.uniform(size=n))
    ang = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([ws.center[0] + rho * np.cos(ang), ws.center[1] + rho * np.sin(ang),
                            rng.uniform(-np.pi, np.pi, n)])


def pose_error(z: np.ndarray, truth: np.ndarray) -> np.ndarray:
    e = np.asarray(z, float) - truth
    e[..., 2] = (e[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return e


@pytest.mark.slow
def test_rendered_error_statistics_match_the_documented_camera(cam, as_built, scenario):
    poses = random_poses(scenario, N_POSES, seed=123)
    errs = []
    for p in poses:
        z = cam.measure(qpos_at(as_built, *p))
        assert z is not None, f"dropout at {p}"  # the documented run had none in 400 poses
        errs.append(pose_error(z, p))
    e = np.array(errs)
    sigma = np.sqrt(np.diag(cam.covariance))  # the documented std (400 poses, other seed)
    std = e.std(axis=0, ddof=1)
    # Relative standard error of a sample std: 1/sqrt(2(n - 1)) = 9.2 % at n = 60, and 3.5 % for
    # the documented value from 400 poses; 4 combined standard errors -> 39 %.
    tol = 4 * math.sqrt(1 / (2 * (N_POSES - 1)) + 1 / (2 * 399))
    np.testing.assert_allclose(std[[0, 1]], sigma[0], rtol=tol)
    np.testing.assert_allclose(std[2], sigma[2], rtol=tol)
    # Unbiased: each mean within 4 standard errors of zero.
    assert np.all(np.abs(e.mean(axis=0)) < 4 * std / math.sqrt(N_POSES)), e.mean(axis=0)
    # The paper's camera: ~100 um. Ours is better; every error stays well under 100 um per axis
    # (5 sigma at 25 um = 125 um bounds a Gaussian sample of 120 with ~1e-4 chance to exceed).
    assert np.abs(e[:, :2]).max() < 5 * sigma[0]


@pytest.mark.parametrize("theta", [-math.pi, -math.pi / 2, -0.3, 0.0, 1.0, math.pi / 2,
                                   math.pi - 1e-3, math.pi])
def test_led_correspondence_at_headings(cam, as_built, theta):
    q = qpos_at(as_built, 0.02, -0.015, theta)
    img = cam.image(q)
    fit = cam.locate(img)
    assert fit is not None
    blobs = C.detect_leds(img)
    import mujoco

    d = mujoco.MjData(as_built.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(as_built.model, d)
    leds = cam.projection.project(np.array([d.site(n).xpos for n in C.LED_SITES]))
    nearest = tuple(int(np.argmin(np.linalg.norm(blobs - p, axis=1))) for p in leds)
    assert fit.order == nearest  # led0..led3 matched to their own blobs
    # Heading within 5 documented sigmas; position within 5 sigmas per axis.
    sigma = np.sqrt(np.diag(cam.covariance))
    err = pose_error(fit.pose, np.array([0.02, -0.015, theta]))
    assert np.all(np.abs(err) < 5 * sigma), err
    assert fit.runner_up > 10 * fit.rms  # the other correspondences are far off


def test_dropouts_are_none_not_exceptions(cam, as_built):
    q = qpos_at(as_built, -0.01, 0.02, 0.4)
    img = cam.image(q)
    assert cam.locate(img) is not None
    blobs = C.detect_leds(img)
    covered = img.copy()
    c, r = np.round(blobs[1]).astype(int)
    covered[r - 4:r + 5, c - 4:c + 5] = img[r + 12, c + 12]  # a patch of brass over one LED
    assert len(C.detect_leds(covered)) == 3 and cam.locate(covered) is None
    assert cam.locate(np.full_like(img, 150)) is None  # nothing in view
    assert cam.measure(qpos_at(as_built, 0.5, 0.0, 0.0)) is None  # robot outside the field


def test_same_seed_same_measurements(as_built, scenario, cam):
    poses = random_poses(scenario, 3, seed=7)
    other = C.make_camera(scenario.camera, as_built, scenario.world)
    twin = C.make_camera(scenario.camera, as_built, scenario.world)
    try:
        a = [other.measure(qpos_at(as_built, *p)) for p in poses]
        b = [twin.measure(qpos_at(as_built, *p)) for p in poses]
    finally:
        other.close()
        twin.close()
    np.testing.assert_array_equal(np.array(a), np.array(b))
    assert not np.array_equal(a[1], a[2])


def test_camera_leaves_the_callers_model_alone(cam, as_built):
    assert as_built.model.light_castshadow.all()  # the camera renders its own copy


def test_camera_frame_is_the_replayed_frame_of_the_same_state(cam, as_built):
    # The camera renders a state (Renderer.render_state); replaying the same state as a
    # trajectory sample (Renderer.render) goes through the same code: the same pixels.
    from stickslip_mj.physics.model import CHANNELS
    from stickslip_mj.physics.trajectory import Trajectory
    from stickslip_mj.render.renderer import Renderer

    quiet = C.RenderedCamera(as_built, cam.view, pixel_noise=0.0)
    q = qpos_at(as_built, 0.013, -0.021, 2.5)
    r = as_built.qpos_address("root")
    q[r + 2] += 2e-5
    legs = [as_built.qpos_address(n) for n in CHANNELS]
    q[legs] = np.linspace(-2e-6, 3e-6, len(legs))
    one = Trajectory(t=np.zeros(1), pose=np.array([[q[r], q[r + 1], 2.5]]),
                     height=np.array([q[r + 2]]), leg_deflection=q[legs][None],
                     voltage=np.zeros((1, len(CHANNELS))), quat=q[None, r + 3:r + 7], meta={})
    try:
        img = quiet.image(q)
        with Renderer(one, view=cam.view, built=quiet._renderer.built) as rend:
            replayed = rend.render(0, trail=False)
    finally:
        quiet.close()
    np.testing.assert_array_equal(img, replayed)
    assert quiet.threshold == C.REDNESS_THRESHOLD and quiet.smooth_px == C.SMOOTH_PX  # no blur


PAPER_CAMERA = "scenarios/paper_experiment_paper_camera.toml"


def test_paper_resolution_camera_has_the_documented_error(as_built):
    # The coarser (400 x 300 px), blurred (0.6 px) camera of the paper's ~100 um accuracy.
    sc = load_scenario(PAPER_CAMERA)
    try:
        cam = C.make_camera(sc.camera, as_built, sc.world)
    except EGLUnavailableError as exc:
        pytest.skip(f"EGL cannot create an OpenGL context here: {exc}")
    with cam:
        # The detector keeps its threshold at the same share of the blurred LED's peak.
        assert 0.5 * C.REDNESS_THRESHOLD < cam.threshold < C.REDNESS_THRESHOLD
        errs, drops = [], 0
        for p in random_poses(sc, N_POSES, seed=321):
            z = cam.measure(qpos_at(as_built, *p))
            if z is None:
                drops += 1
            else:
                errs.append(pose_error(z, p))
    e = np.array(errs)
    # Dropouts: 32 of 400 (8 %) documented; binomial over 60 frames: 4.8 +- 2.1, so 4 standard
    # deviations allow 13.
    assert drops <= 13, drops
    sigma = np.sqrt(np.diag(cam.covariance))
    np.testing.assert_allclose(sigma, [8.8e-5, 8.8e-5, 1.3e-2])  # as measured (docs)
    # As test_rendered_error_statistics_match_the_documented_camera, with n >= 47 frames: the
    # relative SE of a sample std 1/sqrt(2(n - 1)) = 10.4 %, of the documented one (368 frames)
    # 3.7 %; 4 combined standard errors -> 44 %.
    n = len(e)
    tol = 4 * math.sqrt(1 / (2 * (n - 1)) + 1 / (2 * 367))
    std = e.std(axis=0, ddof=1)
    np.testing.assert_allclose(std[[0, 1]], sigma[0], rtol=tol)
    np.testing.assert_allclose(std[2], sigma[2], rtol=tol)
    assert np.all(np.abs(e.mean(axis=0)) < 4 * std / math.sqrt(n)), e.mean(axis=0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-0.06, 0.06), st.floats(-0.06, 0.06), st.floats(-math.pi, math.pi),
       st.permutations(range(4)))
def test_fit_pattern_recovers_pose_and_order(x, y, theta, perm):
    pattern = np.array([[0.007, 0.0], [0.0, 0.007], [-0.007, 0.0], [0.0, -0.0035]])
    c, s = math.cos(theta), math.sin(theta)
    world = pattern @ np.array([[c, -s], [s, c]]).T + [x, y]
    shuffled = world[list(perm)]
    fit = C.fit_pattern(pattern, shuffled)
    assert fit is not None
    # Exact data: only rounding (positions ~0.1 m, 1e-15 relative).
    err = pose_error(fit.pose, np.array([x, y, theta]))
    assert np.all(np.abs(err) < 1e-12)
    assert [perm[i] for i in fit.order] == [0, 1, 2, 3]


def test_fit_pattern_refuses_what_it_cannot_trust():
    pattern = np.array([[0.007, 0.0], [0.0, 0.007], [-0.007, 0.0], [0.0, -0.0035]])
    assert C.fit_pattern(pattern, pattern[:3]) is None  # three LEDs
    square = np.array([[0.007, 0.0], [0.0, 0.007], [-0.007, 0.0], [0.0, -0.007]])
    assert C.fit_pattern(pattern, square) is None  # a symmetric blob set: no good fit
    rng = np.random.default_rng(0)
    assert C.fit_pattern(pattern, rng.uniform(-0.05, 0.05, (9, 2))) is None  # too many blobs
    # A fifth, spurious blob: the right four are still found.
    extra = np.vstack([pattern + [0.01, 0.02], [[0.03, -0.02]]])
    fit = C.fit_pattern(pattern, extra)
    assert fit is not None and fit.order == (0, 1, 2, 3)


def test_analytic_camera_statistics_and_seed():
    cam = C.AnalyticCamera(sigma_xy=2.5e-5, sigma_theta=4e-3, seed=3, rate=25.0)
    assert cam.period == pytest.approx(0.04)
    q = np.zeros(7)
    q[3] = 1.0
    z = np.array([cam.measure(q) for _ in range(4000)])
    # std of a sample std at n = 4000: 1.1 %; 5 % is 4.5 standard errors.
    np.testing.assert_allclose(z.std(axis=0), [2.5e-5, 2.5e-5, 4e-3], rtol=0.05)
    twin = C.AnalyticCamera(sigma_xy=2.5e-5, sigma_theta=4e-3, seed=3)
    np.testing.assert_array_equal(z[:5], [twin.measure(q) for _ in range(5)])


def test_make_camera_kinds(as_built, scenario):
    assert C.make_camera(replace(scenario.camera, kind="none"), as_built, scenario.world) is None
    a = C.make_camera(replace(scenario.camera, kind="analytic"), as_built, scenario.world)
    assert isinstance(a, C.AnalyticCamera)
    np.testing.assert_allclose(np.sqrt(np.diag(a.covariance)), [2.5e-5, 2.5e-5, 4e-3])


def test_workspace_view_inscribes_the_workspace(as_built, scenario):
    from stickslip_mj.render.framing import camera_projection

    ws = scenario.world.workspace
    view = C.workspace_view(ws.center, ws.radius, width=640, height=480)
    proj = camera_projection(as_built.model, view, width=640, height=480)
    ang = np.linspace(0, 2 * np.pi, 73)
    rim = np.column_stack([ws.radius * np.cos(ang), ws.radius * np.sin(ang), np.zeros_like(ang)])
    px = proj.project(rim)
    # Inscribed with the 2 % margin: the rim's top and bottom lie 240/1.02 px from the centre.
    assert px[:, 1].min() > 0 and px[:, 1].max() < 479
    assert (px[:, 1].max() - px[:, 1].min()) == pytest.approx(480 / 1.02, abs=1.0)


MINIMAL = {"workspace": {"center": [0.0, 0.0], "radius": 0.06},
           "robot": {"radius": 0.012, "start": [0.03, 0.0, 0.0], "goal": [0.0, 0.0, 0.0]}}


@pytest.mark.parametrize(("key", "value", "message"), [
    ("kind", "stereo", "camera.kind must be one of none, analytic, rendered"),
    ("rate", 0.0, "camera.rate must be > 0"),
    ("width", 0, "camera.width must be an integer >= 1"),
    ("height", 5000, "camera.height must be at most 4096"),
    ("pixel_noise", -1.0, "camera.pixel_noise must be >= 0"),
    ("blur", -0.5, "camera.blur must be >= 0"),
    ("sigma_xy", 0.0, "camera.sigma_xy must be > 0"),
    ("sigma_theta", math.inf, "camera.sigma_theta must be a finite number"),
    ("seed", -1, "camera.seed must be an integer >= 0"),
    ("lens", 1, "unknown key camera.lens"),
])
def test_camera_table_refuses_bad_values(key, value, message):
    with pytest.raises(ScenarioError, match=message.replace(".", r"\.")) as exc:
        scenario_from_dict({**MINIMAL, "camera": {key: value}})
    assert "\n" not in str(exc.value)


def test_camera_table_defaults():
    cam = scenario_from_dict(MINIMAL).camera
    assert (cam.kind, cam.rate, cam.width, cam.height, cam.seed) == ("none", 25.0, 640, 480, 0)
    assert (cam.sigma_xy, cam.sigma_theta) == (C.MEASURED_SIGMA_XY, C.MEASURED_SIGMA_THETA)
    assert cam.blur == 0.0


def test_experiment_scenario_is_the_section_v_setup(scenario):
    w = scenario.world
    assert w.robot_radius == 0.014 and len(w.obstacles) == 1 and w.obstacles[0].radius == 0.014
    np.testing.assert_array_equal(scenario.goal, [0.0, 0.0, 0.0])
    start = scenario.start[:2]
    assert 0.035 <= np.linalg.norm(start) <= 0.045
    # The straight line to the target is blocked: it passes within r_obs + r_robot of the
    # obstacle's centre (between the endpoints).
    c = np.asarray(w.obstacles[0].center)
    s = np.clip(c @ start / (start @ start), 0, 1)
    assert np.linalg.norm(c - s * start) < w.obstacles[0].radius + w.robot_radius
    assert scenario.estimator.stop_distance == 1e-4
