"""The closed loop on the physics model: contacts as collision evidence, both controllers on a
short scenario, and the loop's plumbing (re-centring scan, phase carried across periods)."""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest

from controllers import Disc, SphereWorld
from stickslip_mj.closed_loop.episodes import make_sensing, run_physics
from stickslip_mj.closed_loop.loop import LoopSettings, commands_for, run_closed_loop
from stickslip_mj.closed_loop.loop_result import path_jerkiness
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.drive import Mode
from stickslip_mj.physics.world_scene import build_navigation_model

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "scenarios"


class Constant:
    """A 'controller' that always requests the same body velocity."""

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def commands(self, q, previous=None):
        return np.tile(self.u, (len(q), 1)), np.full(len(q), -1)


@pytest.fixture(scope="module")
def short_runs():
    sc = load_scenario(SCENARIOS / "physics_short.toml")
    return sc, run_physics(sc, ("favoured", "whole-space"), preset="as-built", t_end=1.0)


def test_contact_sensor_sees_a_collision(as_built):
    # An obstacle 0.3 mm from the platform's rim, and a request straight at it (10 mm/s for
    # 0.1 s = 1 mm of travel): the bumper must touch it, and MuJoCo's contact says so.
    world = SphereWorld(Disc((0.0, 0.0), 0.06), (Disc((0.0, 0.0173), 0.004),), 0.0)
    built = build_navigation_model("as-built", world)
    imap = InverseMap.for_model(as_built)
    (r,) = run_closed_loop([built], [Constant([0.0, 0.01, 0.0])], [imap], world=world,
                           start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0),
                           settings=LoopSettings(t_end=0.1), nthread=1)
    assert r.collided
    assert r.pose[-1, 1] > 0.0002  # it did move towards the obstacle


def test_both_controllers_reach_towards_the_goal_without_touching(short_runs):
    sc, runs = short_runs
    start = np.hypot(*sc.start[:2])
    for r in runs:
        assert not r.collided  # from the bumper's contact sensor
        assert r.min_clearance_m > 0
        assert r.final_distance_m < 0.5 * start
        assert np.all(np.isfinite(r.pose))


def test_favoured_law_moves_one_axis_at_a_time_without_chattering(short_runs):
    _, runs = short_runs
    fav = next(r for r in runs if r.label == "favoured")
    moving = np.abs(fav.u) > 0
    assert np.all(moving.sum(axis=1) <= 1)  # Proposition 1: u = u o sigma_j
    # Chattering is an axis change undone at the next period (a->b->a). With h = 1 the law did
    # that at every period where |g_x| ~ |g_y|; with the hysteresis h = 1.5 an axis is kept
    # until another scores 1.5 times higher, which one 10 ms period of motion cannot undo.
    d = fav.direction[fav.direction >= 0]
    change = np.flatnonzero(np.diff(d)) + 1  # index where a new axis starts
    runs = np.diff(np.concatenate([change, [len(d)]]))
    assert np.all(runs[:-1] >= 2)


def test_scanning_requests_recentre_and_stepping_ones_pass(as_built):
    imap = InverseMap.for_model(as_built)
    small = commands_for(imap, np.array([1e-4, 0.0, 0.0]))
    assert all(c.mode is Mode.SCANNING and c.recenter for c in small.values())
    fast = commands_for(imap, np.array([0.01, 0.0, 0.0]))
    assert fast[next(iter(fast))].mode is Mode.STEPPING


def test_jerkiness_of_simple_paths():
    line = np.stack([np.linspace(0, 0.01, 50), np.zeros(50)], 1)
    assert path_jerkiness(line) == 0.0
    corner = np.concatenate([line, line[-1] + np.stack([np.zeros(50), line[:, 0]], 1)[1:]])
    # One right angle over 20 mm of path: pi/2 / 0.02 m.
    assert path_jerkiness(corner) == pytest.approx(np.pi / 2 / 0.02, rel=1e-9)


@pytest.mark.slow
def test_section_v_filter_beats_the_camera_and_the_stop_rule_holds():
    sc = load_scenario(SCENARIOS / "paper_experiment.toml")
    # The analytic camera has the rendered one's measured statistics (docs/experiment.md) and
    # costs nothing, so the whole experiment runs here; the rendered one is tested in
    # tests/closed_loop/test_camera.py.
    # Start 7 mm from the target (the scenario's 40 mm takes 9 s at its 5 mm/s cap).
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, kind="analytic")
                             ).moved(start=np.array([-0.006, -0.004, 0.2]))
    (r,) = run_physics(sc, ("favoured",), preset="as-built", t_end=6.0)
    assert r.stopped_at is not None and not r.collided
    fb = r.feedback_errors()
    # The stop rule: the run ends at the first control instant whose estimated distance is
    # under 100 um.
    assert fb["estimated_final_distance_m"] < sc.estimator.stop_distance
    est = np.hypot(*(r.used[:-1, :2] - r.goal[:2]).T)
    assert np.all(est >= sc.estimator.stop_distance)
    # At the camera frames the filtered pose is closer to the truth than the raw measurement.
    assert fb["estimate_error_rms_at_frames_m"] < fb["measurement_error_rms_m"]


# make test-all: a second Section V run, ~25 s; test_estimation.py keeps the filter in make test
@pytest.mark.slow
def test_filter_beats_the_camera_on_a_seed_and_start_it_was_not_tuned_on(as_built):
    """The filter's settings were chosen on the shipped start and camera seed 0
    (docs/experiment.md); here a 1 s closed loop from another start with camera seed 7."""
    sc = load_scenario(SCENARIOS / "paper_experiment.toml")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, kind="analytic"),
                             estimator=dataclasses.replace(sc.estimator, stop_distance=0.0),
                             ).moved(start=np.array([0.004, -0.003, -0.4]))
    (r,) = run_physics(sc, ("favoured",), preset="as-built", t_end=1.0, seed=7)
    assert not r.collided and r.final_distance_m < 0.9 * np.hypot(*sc.start[:2])
    # The filter starts from the first frame, not from the true start.
    np.testing.assert_array_equal(r.used[0], r.measured[0])
    assert not np.array_equal(r.used[0], r.pose[0])
    # One run has 26 frames: too few to tell a ratio of RMS errors of ~0.9 from 1. The filter is
    # therefore run again, as the loop builds it, on this run's true poses and commands (the
    # physics' real velocity errors) with M fresh camera seeds, and the errors are pooled.
    m_runs, period = 200, float(r.t[1] - r.t[0])
    e_meas, e_est = [], []
    for m in range(m_runs):
        s = make_sensing(sc, as_built, seed=1000 + m)
        next_frame = 0.0
        for p, t in enumerate(r.t):
            if t + 1e-12 >= next_frame:  # the loop's frame rule
                next_frame += s.camera.period
                z = s.camera.measure_pose(r.pose[p])
                s.estimator.update(z)
                e_meas.append(z[:2] - r.pose[p, :2])
                e_est.append(s.estimator.mean[:2] - r.pose[p, :2])
            s.estimator.predict(r.u[p], period)
    e_meas, e_est = np.array(e_meas), np.array(e_est)
    ratio = math.sqrt(np.mean(e_est**2) / np.mean(e_meas**2))
    # Standard error of the ratio of RMS values over the n = 2 x 26 x M scalar errors (x and y
    # at every frame of every run): the camera's are white, relative SE 1/sqrt(2n); the filter's
    # are AR(1) with coefficient a = 1 - K, K = P/(P + R) the gain (>= 0.55 in this run, from the
    # filter's covariance; a = 0.6 bounds it), relative SE sqrt((1 + a^2)/(1 - a^2)/(2n)). Taken
    # as independent (they are positively correlated, which makes the true SE smaller): 1.2 % at
    # M = 200. The filter must beat the camera by 4 of them (measured: 0.89; 0.95 over the first
    # 0.55 s, when the robot turns and the rotation lever's process noise lets the filter follow
    # the camera, 0.8 once it translates at 4 mm/s).
    n, a = e_meas.size, 0.6
    se = math.sqrt(1 / (2 * n) + (1 + a * a) / (1 - a * a) / (2 * n))
    assert ratio < 1 - 4 * se, (ratio, se)


def test_a_physics_navigate_compiles_the_model_once(monkeypatch):
    import mujoco

    from stickslip_mj.physics.model import build_model

    sc = load_scenario(SCENARIOS / "physics_short.toml")
    # The navigation scene stands for the robot in the maps' provenance checks: its hash is the
    # robot model files'.
    scene = build_navigation_model("as-built", sc.world)
    assert scene.model_hash == build_model("as-built").model_hash
    compile_ = mujoco.MjSpec.compile
    calls = []

    def counted(spec, *args, **kwargs):
        calls.append(spec)
        return compile_(spec, *args, **kwargs)

    monkeypatch.setattr(mujoco.MjSpec, "compile", counted)
    (r,) = run_physics(sc, ("favoured",), preset="as-built", t_end=0.01)
    assert len(r.t) == 2 and len(calls) == 1  # the scene, the inverse map and (3)-(4) share it
