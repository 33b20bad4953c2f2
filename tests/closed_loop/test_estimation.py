"""The pose Kalman filter: steady-state accuracy against theory, SPD covariance, stop rule."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import ScenarioError, se2_step, wrap_angle
from stickslip_mj.closed_loop.camera import AnalyticCamera
from stickslip_mj.closed_loop.estimation import (
    FrictionLimitedPrediction,
    PoseKalmanFilter,
    make_estimator,
    steady_state_ratio,
    stop_reached,
)
from stickslip_mj.closed_loop.scenario import EstimatorSettings, load_scenario, scenario_from_dict
from stickslip_mj.core.errors import UserError

EXPERIMENT = "scenarios/paper_experiment.toml"
SETTINGS = EstimatorSettings(kind="kalman", process_noise_xy=1e-4, process_noise_theta=1e-2,
                             velocity_noise_ratio=0.3, stop_distance=1e-4)
DT = 0.01  # s, control period
PER_FRAME = 4  # predictions per camera frame (25 Hz camera)
U = np.array([2e-3, 2e-3, 0.0])  # m/s: equal on both body axes, so the velocity error is isotropic
N_FRAMES = 4000
BURN_IN = 100  # frames; the gain converges like (1 - K)^n with K ~ 0.5


def synthetic_run(seed: int, n_frames: int = N_FRAMES):
    """Truth moved by the filter's own model, measured by the analytic camera, filtered.

    Returns:
        (truth (n, 3), measurements (n, 3), estimates (n, 3), last covariance (3, 3)).
    """
    rng = np.random.default_rng(seed)
    cam = AnalyticCamera(rate=1 / (PER_FRAME * DT), seed=seed + 1)
    q = np.zeros(3)
    kf = PoseKalmanFilter(SETTINGS, cam.covariance, q0=cam.measure_pose(q))
    qc = np.array([SETTINGS.process_noise_xy] * 2 + [SETTINGS.process_noise_theta])
    truth, meas, est = [], [], []
    for _ in range(n_frames):
        for _ in range(PER_FRAME):
            e = SETTINGS.velocity_noise_ratio * np.abs(U) * rng.standard_normal(3)
            q = se2_step(q[None], (U + e)[None], DT)[0]
            q = q + qc * math.sqrt(DT) * rng.standard_normal(3)
            kf.predict(U, DT)
        z = cam.measure_pose(q)
        kf.update(z)
        truth.append(q.copy())
        meas.append(z)
        est.append(kf.mean)
    return np.array(truth), np.array(meas), np.array(est), kf.cov


def _err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return d


@pytest.fixture(scope="module")
def run():
    return synthetic_run(0)


def test_filter_beats_the_camera_as_the_steady_state_gain_says(run):
    truth, meas, est, cov = run
    cam = AnalyticCamera()
    r = np.diag(cam.covariance)
    # Per frame each axis is a random walk of variance Q = n (q^2 dt + (r_u u)^2 dt^2) (isotropic
    # velocity error since u_x = u_y; theta has no commanded motion), measured with variance R.
    # The x-theta coupling through F adds (u dt)^2 P_theta ~ 2e-15 m^2 per step against
    # Q/n ~ 1.4e-10 m^2: negligible.
    qv = np.array([SETTINGS.process_noise_xy] * 2 + [SETTINGS.process_noise_theta]) ** 2 * DT
    qv += (SETTINGS.velocity_noise_ratio * U * DT) ** 2
    qv *= PER_FRAME
    expected = np.array([steady_state_ratio(qi, ri) for qi, ri in zip(qv, r, strict=True)])
    assert np.all(expected < 0.8)  # the check below is meaningful: the filter does help
    e_meas = _err(meas, truth)[BURN_IN:]
    e_est = _err(est, truth)[BURN_IN:]
    ratio = np.sqrt((e_est**2).mean(axis=0) / (e_meas**2).mean(axis=0))
    # Standard error of the ratio of RMS values over n frames: the measurement errors are white,
    # relative SE 1/sqrt(2n); the filtered ones are AR(1) with coefficient a = 1 - K <= 0.6,
    # relative SE sqrt((1 + a^2)/(1 - a^2)/(2n)). Together (independent, which overstates it)
    # ~ 1.9 % at n = 3900; 4 standard errors -> 8 %.
    n = len(e_est)
    a = 0.6
    se = math.sqrt(1 / (2 * n) + (1 + a * a) / (1 - a * a) / (2 * n))
    np.testing.assert_allclose(ratio, expected, rtol=4 * se)
    # The filter's own covariance converges to the steady posterior P+ = ratio^2 R (exact
    # algebra; only the negligible coupling above differs: 1e-3 is ample).
    np.testing.assert_allclose(np.diag(cov), expected**2 * r, rtol=1e-3)


def test_same_seed_same_run_other_seed_differs():
    a = synthetic_run(5, 200)
    b = synthetic_run(5, 200)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[2], synthetic_run(6, 200)[2])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-2, 2),
                          st.floats(1e-4, 0.1), st.booleans()), min_size=1, max_size=40),
       st.floats(-math.pi, math.pi))
def test_covariance_stays_symmetric_positive_definite(steps, theta0):
    cam = AnalyticCamera()
    kf = PoseKalmanFilter(SETTINGS, cam.covariance, q0=[0.0, 0.0, theta0])
    rng = np.random.default_rng(0)
    for ux, uy, w, dt, measured in steps:
        kf.predict(np.array([ux, uy, w]), dt)
        kf.update(cam.measure_pose(kf.mean + 1e-4 * rng.standard_normal(3)) if measured else None)
        p = kf.cov
        np.testing.assert_array_equal(p, p.T)
        assert np.linalg.eigvalsh(p).min() > 0
        assert -math.pi <= kf.mean[2] < math.pi


def test_prediction_is_the_exact_se2_step():
    q0 = np.array([0.01, -0.02, 3.0])
    u = np.array([4e-3, -1e-3, 0.7])
    kf = PoseKalmanFilter(SETTINGS, np.eye(3) * 1e-8, q0=q0)
    for _ in range(10):
        kf.predict(u, 0.05)
    ref = q0[None]
    for _ in range(10):
        ref = se2_step(ref, u[None], 0.05)
    # Same formula, different association of the sums: rounding only (positions ~1e-2 m).
    np.testing.assert_allclose(kf.mean[:2], ref[0, :2], rtol=0, atol=1e-16)
    assert abs(wrap_angle(kf.mean[2] - ref[0, 2])) < 1e-14


def test_theta_innovation_is_wrapped():
    kf = PoseKalmanFilter(SETTINGS, np.diag([1e-8, 1e-8, 1e-4]), q0=[0.0, 0.0, math.pi - 0.01])
    kf.update(np.array([0.0, 0.0, -math.pi + 0.01]))  # 0.02 rad away across the cut
    # Equal prior and measurement variances: the estimate is the midpoint, pi, kept as -pi
    # ([-pi, pi), controllers.wrap_angle).
    assert kf.mean[2] == pytest.approx(-math.pi, abs=1e-12)


def test_stop_rule():
    assert stop_reached(5e-5, 1e-4) and not stop_reached(1e-4, 1e-4)  # strict: "under"
    assert not stop_reached(0.0, 0.0)  # 0: never stop


def test_filter_starts_from_its_first_frame():
    cam = AnalyticCamera(seed=4)
    kf = PoseKalmanFilter(SETTINGS, cam.covariance)
    assert not kf.ready and np.all(np.isnan(kf.mean))
    kf.predict(U, DT)  # nothing to advance yet
    kf.update(None)  # a dropout does not start it
    assert not kf.ready
    z = cam.measure_pose([0.01, -0.02, 3.0])
    kf.update(z)
    assert kf.ready
    np.testing.assert_array_equal(kf.mean, z)
    np.testing.assert_array_equal(kf.cov, cam.covariance)
    kf.update(z)  # from now on measurements are fused: equal variances halve the covariance
    np.testing.assert_allclose(kf.cov, cam.covariance / 2, rtol=1e-12)


def test_friction_limited_prediction_ramps_up_and_stops_at_once():
    kf = PoseKalmanFilter(SETTINGS, np.eye(3) * 1e-8, q0=[0.0, 0.0, 0.0])
    flp = FrictionLimitedPrediction(kf, acceleration=1.5, leg_radius=0.01)
    assert flp.ready
    # From rest towards 28 mm/s on x at 1.5 m/s^2: 15 mm/s after one 10 ms period, a mean
    # speed of 7.5 mm/s over it, so x = a dt^2 / 2 = 75 um.
    flp.predict(np.array([0.028, 0.0, 0.0]), 0.01)
    assert flp.mean[0] == pytest.approx(0.5 * 1.5 * 0.01**2, rel=1e-12)
    np.testing.assert_allclose(flp.v, [0.015, 0.0, 0.0], rtol=1e-12)
    flp.predict(np.zeros(3), 0.01)  # a stopped sawtooth stops the body at once
    assert flp.mean[0] == pytest.approx(0.5 * 1.5 * 0.01**2, rel=1e-12)
    np.testing.assert_array_equal(flp.v, np.zeros(3))


def test_bad_input_is_one_line():
    for q0 in ([0.0, math.nan, 0.0],):
        with pytest.raises(UserError, match="finite"):
            PoseKalmanFilter(SETTINGS, np.eye(3), q0=q0)
    with pytest.raises(UserError, match="positive definite"):
        PoseKalmanFilter(SETTINGS, np.diag([1.0, 1.0, -1.0]), q0=[0, 0, 0])
    with pytest.raises(UserError, match="symmetric"):
        PoseKalmanFilter(SETTINGS, np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), q0=[0, 0, 0])


def test_make_estimator_from_the_experiment():
    scen = load_scenario(EXPERIMENT)
    cam = AnalyticCamera(sigma_xy=scen.camera.sigma_xy, sigma_theta=scen.camera.sigma_theta)
    kf = make_estimator(scen.estimator, cam)
    assert isinstance(kf, PoseKalmanFilter)
    assert not kf.ready  # it starts from the first camera frame, not from the true start
    np.testing.assert_array_equal(kf.cov, cam.covariance)
    assert kf.settings.stop_distance == 1e-4
    assert make_estimator(replace(scen.estimator, kind="none"), cam) is None


MINIMAL = {"workspace": {"center": [0.0, 0.0], "radius": 0.06},
           "robot": {"radius": 0.012, "start": [0.03, 0.0, 0.0], "goal": [0.0, 0.0, 0.0]}}


def test_section_v_tables_default_and_parse():
    scen = scenario_from_dict(MINIMAL)
    assert scen.physics.control_period == 0.01 and scen.physics.t_end == 20.0
    assert scen.physics.preset == "as-built" and scen.physics.record_every == 50
    assert scen.physics.stop_distance == 0.0
    assert scen.camera.kind == "none" and scen.estimator.kind == "none"
    assert scen.estimator.stop_distance == 1e-4
    exp = load_scenario(EXPERIMENT)
    assert exp.camera.kind == "rendered" and exp.estimator.kind == "kalman"


@pytest.mark.parametrize(("table", "key", "value", "message"), [
    ("physics", "control_period", 0.0, "physics.control_period must be > 0"),
    ("physics", "t_end", math.inf, "physics.t_end must be a finite number"),
    ("physics", "record_every", 0, "physics.record_every must be an integer >= 1"),
    ("physics", "record_every", 2.5, "physics.record_every must be an integer"),
    ("physics", "stop_distance", -1e-3, "physics.stop_distance must be >= 0"),
    ("physics", "preset", "", "physics.preset must be one of"),
    ("physics", "bogus", 1, "unknown key physics.bogus"),
    ("estimator", "kind", "particle", "estimator.kind must be one of none, kalman"),
    ("estimator", "process_noise_xy", -1.0, "estimator.process_noise_xy must be >= 0"),
    ("estimator", "velocity_noise_ratio", math.nan, "must be a finite number"),
    ("estimator", "stop_distance", -1e-4, "estimator.stop_distance must be >= 0"),
])
def test_section_v_tables_refuse_bad_values(table, key, value, message):
    with pytest.raises(ScenarioError, match=message.replace(".", r"\.")) as exc:
        scenario_from_dict({**MINIMAL, table: {key: value}})
    assert "\n" not in str(exc.value)
