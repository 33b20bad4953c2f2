"""The closed loop on the physics model: contacts as collision evidence, both controllers on a
short scenario, and the loop's plumbing (re-centring scan, phase carried across periods)."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from controllers import Disc, SphereWorld
from stickslip_mj.closed_loop.episodes import run_physics
from stickslip_mj.closed_loop.loop import (
    LoopSettings,
    commands_for,
    path_jerkiness,
    run_closed_loop,
)
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.drive import Mode
from stickslip_mj.physics.world_scene import build_navigation_model

SCENARIOS = pathlib.Path(__file__).resolve().parents[1] / "scenarios"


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


def test_section_v_filter_beats_the_camera_and_the_stop_rule_holds():
    import dataclasses

    sc = load_scenario(SCENARIOS / "paper_experiment.toml")
    # The analytic camera has the rendered one's measured statistics (docs/experiment.md) and
    # costs nothing, so the whole experiment runs here; the rendered one is tested in
    # tests/test_camera.py.
    # Start 7 mm from the target (the scenario's 40 mm takes 9 s at its 5 mm/s cap).
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, kind="analytic"),
                             start=np.array([-0.006, -0.004, 0.2]))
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
