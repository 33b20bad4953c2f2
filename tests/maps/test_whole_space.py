"""The whole space on the physics (maps.whole_space), the laws' saturation choice and the
velocity-error split."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers import FavouredController, Saturation, WholeSpaceController, spanning_constant
from controllers.directions import PHYSICS
from controllers.shaping import body_gradient
from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.whole_space import (
    DEFAULT_INTERIOR,
    FAVOURED_THRESHOLD,
    PATTERNS,
    SHARES,
    WholeSpaceData,
    WholeSpaceMap,
    favoured_set,
    shipped_favoured_set,
    whole_space_requests,
)

L = 0.01  # m, the leg radius the data's provenance names
U = np.array([0.024, 0.022, 3.4])  # normalisation, about the as-built limits


def synthetic(response, interior: int = 40, seed: int = 0) -> WholeSpaceData:
    """A whole-space measurement of a known response ``performed = response(requested)``."""
    req, dirs, share = whole_space_requests(U, interior=interior, seed=seed)
    perf = np.array([response(r) for r in req])
    prov = dict(preset="as-built", seed=3, model_hash="x", drive="vector", length_scale=L,
                date="2026-12-15T00:00:00+00:00")
    return WholeSpaceData(req, perf, np.zeros_like(req), dirs, share, U, prov)


def test_favoured_set_takes_each_direction_up_to_its_last_good_share():
    # Error share per direction: axes 0.1 at every share; face diagonals 0.1 up to share 0.5
    # and 0.5 beyond (past the threshold); corners 0.5 from the start (never favoured).
    def response(u):
        n = np.count_nonzero(u)
        share = np.max(np.abs(u) / U)
        bad = (n == 3) or (n == 2 and share > 0.5 + 1e-9)
        return u * (1 - (0.5 if bad else 0.1))

    fs = favoured_set(synthetic(response, interior=0), margin=0.0)
    n_axes, n_faces = 6, 12
    assert len(fs.vectors) == n_axes + n_faces
    sc = np.array([1.0, 1.0, L])
    for p, v, c in zip(fs.patterns, fs.speeds, fs.c, strict=True):
        top = 1.0 if np.count_nonzero(p) == 1 else 0.5
        assert v == pytest.approx(np.linalg.norm(top * p * U * sc))
        assert c == pytest.approx(0.1)
    corners = np.flatnonzero(np.count_nonzero(PATTERNS, axis=1) == 3)
    assert np.isnan(fs.all_c[corners, 1:]).all()  # failed at the first share
    assert fs.kappa > 0.577  # the axes' and more: spans at least as the axes do
    hd = fs.half_directions()
    assert len(hd.vectors) == 18 and np.allclose(np.linalg.norm(hd.vectors, axis=1), 1)


def test_a_set_that_does_not_span_is_refused_in_one_line():
    def response(u):  # only +x, +y, +theta and their diagonals meet the threshold
        return u * (0.9 if np.all(u >= 0) else 0.1)

    fs = favoured_set(synthetic(response, interior=0), margin=0.0)
    assert spanning_constant(fs.vectors) <= 0
    with pytest.raises(UserError, match="cannot steer") as err:
        fs.half_directions()
    assert "\n" not in str(err.value)


# make test-all: a fit and its round trip on the physics, ~11 s; the learned map's refusals stay
# in make test
@pytest.mark.slow
def test_learned_map_round_trips_where_it_was_not_fitted():
    """A smooth response (a gain error and a coupling, as the drive's): the map's request for a
    target held back from the fit performs that target within the map's own leave-one-out
    accuracy (its largest relative error), the accuracy it states."""
    mix = np.array([[0.85, 0.05, 0.02], [-0.04, 0.9, 0.03], [0.02, -0.03, 0.8]])

    def response(u):
        x = u / U
        return (mix @ x + 0.05 * x * np.abs(x)) * U

    data = synthetic(response, interior=60)
    imap = InverseMap.for_model(_as_built())
    m = WholeSpaceMap(data, imap, _as_built())
    loo = m.leave_one_out()
    rng = np.random.default_rng(7)
    targets = rng.uniform(-0.6, 0.6, (30, 3)) * U
    targets = targets[m.reachable(targets)]
    assert len(targets) >= 20
    for t in targets:
        r = m.request_for(t)
        err = np.linalg.norm((response(r) - t) / U) / np.linalg.norm(t / U)
        assert err <= loo.max()


def test_learned_map_refuses_what_it_cannot_reach():
    data = synthetic(lambda u: 0.9 * u, interior=0)
    m = WholeSpaceMap(data, InverseMap.for_model(_as_built()), _as_built())
    far = 2.0 * U
    with pytest.raises(UserError, match="outside the measured reachable set") as err:
        m.commands(far)
    assert "\n" not in str(err.value)
    t = m.reach(far)
    assert 0 < t < 1 and m.reachable(t * far)[0]
    m.commands(far, saturate=True)  # scaled down along its ray instead


def _as_built():
    from stickslip_mj.physics.model import build_model

    return build_model("as-built")


def test_shipped_whole_space_map_gives_a_spanning_physics_set():
    built = _as_built()
    data = WholeSpaceData.for_model(built)
    assert data.drive == "vector"
    assert len(data.requested) == len(PATTERNS) * len(SHARES) + DEFAULT_INTERIOR
    fs = shipped_favoured_set(built)
    assert np.all(fs.c < FAVOURED_THRESHOLD) and fs.kappa > 0
    scen = load_scenario("paper_sim")
    scen = dataclasses.replace(scen, controller=dataclasses.replace(
        scen.controller, directions=PHYSICS))
    law = scen.make_controller("favoured", physics_directions=fs.half_directions())
    assert law.directions.name == "physics"
    u, k = law.commands(np.array([[0.02, 0.03, 1.0]]))
    assert 0 <= k[0] < len(fs.vectors) and np.all(np.isfinite(u))


# -- saturation ---------------------------------------------------------------------------------


def test_saturation_shapes_share_the_linear_gain_and_bound_the_speed():
    scen = load_scenario("paper_sim")
    nav = scen.navigation_function()
    u_max = np.array([0.02, 0.02, 1.0])
    near = scen.goal + np.array([[1e-9, -2e-9, 1e-8]])  # |g~| << a: the linear region
    far = np.array([[0.0, -0.035, 2.0]])  # free, 35 mm from the goal
    a = 0.05  # 1/m: far below |g~| ~ 1 /m at ``far``, far above it at ``near``
    fav = {s: FavouredController(nav, u_max, a, saturation=s) for s in Saturation}
    ws = {s: WholeSpaceController(nav, u_max, a, saturation=s) for s in Saturation}
    # In the linear region x / (a + x) and the clip x / a differ by the factor a / (a + |g~|):
    # relatively by |g~| / a at most (g~ the scaled gradient, 1/m).
    g = body_gradient(nav, near)[0] / np.array([1.0, 1.0, nav.heading_length])
    rtol = float(np.linalg.norm(g)) / a
    assert rtol < 1e-2
    for group in (fav, ws):
        lin = [group[s].commands(near)[0] for s in Saturation]
        for u in lin[1:]:
            np.testing.assert_allclose(u, lin[0], rtol=rtol)
        for s in Saturation:
            assert np.all(np.abs(group[s].commands(far)[0]) <= u_max * (1 + 1e-12))
    # Far from the goal the clip is at the limit and x / (a + x) below it.
    (u_clip,), (u_rat,) = fav[Saturation.CLIP].commands(far)[0], fav[Saturation.RATIONAL].commands(
        far)[0]
    j = int(np.argmax(np.abs(u_clip) / u_max))
    assert abs(u_clip[j]) == pytest.approx(u_max[j]) and abs(u_rat[j]) < abs(u_clip[j])
    # "own" is the paper's pair: favoured rational, whole-space clip.
    np.testing.assert_array_equal(fav[Saturation.OWN].commands(far)[0],
                                  fav[Saturation.RATIONAL].commands(far)[0])
    np.testing.assert_array_equal(ws[Saturation.OWN].commands(far)[0],
                                  ws[Saturation.CLIP].commands(far)[0])


# -- the velocity-error split -------------------------------------------------------------------


def test_velocity_error_split_separates_the_periods_after_a_switch():
    """Requests along x then y, performed exactly except in the two periods after the switch."""
    n, dt = 10, 0.01
    u = np.zeros((n, 3))
    u[:5, 0] = 0.01
    u[5:, 1] = 0.01
    direction = np.array([0] * 5 + [1] * 5)
    steps = u * dt
    steps[5:7] *= 0.5  # the start-up transient: half the requested motion
    pose = np.vstack([np.zeros(3), np.cumsum(steps[:-1], axis=0)])
    r = LoopResult(label="t", trajectory=None, t=np.arange(n) * dt, pose=pose, used=pose,
                   measured=np.full((n, 3), np.nan), u=u, direction=direction,
                   distance=np.ones(n), clearance=np.ones(n), collided=False, stopped_at=None,
                   goal=np.zeros(3))
    after, rest = r.velocity_error_split()
    assert after == pytest.approx(0.5) and rest == pytest.approx(0.0, abs=1e-12)
    assert 0 < r.velocity_error_share() < after


def test_learned_map_passes_through_the_origin_exactly():
    """No drive, no motion: the fit keeps F(0) = 0 at any smoothing (a fit beside the origin
    biased every small request, and the law circled 1.5 um about the goal)."""
    rng = np.random.default_rng(3)
    data = synthetic(lambda u: u * (0.9 + 0.05 * rng.standard_normal(3)), interior=40)
    m = WholeSpaceMap(data, InverseMap.for_model(_as_built()), _as_built(), smoothing=0.1)
    np.testing.assert_allclose(m.forward(np.zeros((1, 3)))[0], 0.0, atol=1e-12 * U.max())
    np.testing.assert_allclose(m.request_for(np.zeros(3)), 0.0, atol=1e-12 * U.max())
