"""The clearance bound on each control period's displacement (controllers/step_bound.py)."""

import dataclasses

import numpy as np
import pytest

from controllers import PaperError, scenario_from_dict, simulate
from controllers.random_scenarios import random_scenario
from controllers.step_bound import FRACTION, StepBound
from controllers.velocity_error import Spread


def _seed4():
    data = random_scenario(4)  # the world where the sampled transformation law collided
    data["navigation"] = {"kind": "transformation"}
    scen = scenario_from_dict(data)
    return scen, scen.transformation()


@pytest.mark.parametrize("law", ["favoured", "whole-space"])
def test_random_world_4_no_longer_collides(law):
    # Without the bound the law drives into the outer wall from the start (seed 4's goal lies
    # 0.94 rho from the centre, so the outer map's band is 2 mm wide) and the sampled law steps
    # through it within 0.2 s; with it, the clearance stays positive at every sample. 0.5 s is
    # long enough for both: the unbounded run collides at 0.09 s (whole-space) and 0.16 s
    # (favoured); the bounded whole-space run is within 0.05 mm of the wall from 0.25 s on.
    scen, nav = _seed4()
    # the bound alone: the line search (controllers/line_search.py, on by default) also
    # shortens a sampled step that would leave the free set, which is not the bound's proof
    ctrl = dataclasses.replace(scen.make_controller(law, nav), line_search=None)
    assert ctrl.step_bound is not None
    run = dict(q0=scen.start, dt=scen.controller.dt, t_end=0.5, seed=0)
    free = simulate(scen.world, nav, dataclasses.replace(ctrl, step_bound=None),
                    scen.error_model(), **run)
    bounded = simulate(scen.world, nav, ctrl, scen.error_model(), **run)
    assert free.collided
    assert not bounded.collided and bounded.min_clearance_m > 0
    # Every period: the displacement is within the bound, itself within f of the clearance
    # (rounding: a few ulps of the millimetre steps, 1e-15 m).
    step = np.linalg.norm(np.diff(bounded.pose[:, :2], axis=0), axis=1)
    assert np.all(step <= FRACTION * bounded.clearance[:-1] + 1e-15)


@pytest.mark.parametrize("spread,floor", [(Spread.STD, 0.0), (Spread.VARIANCE, 0.0),
                                          (Spread.STD, 0.05)])
def test_bounded_commands_keep_direction_and_fit_the_clearance(spread, floor):
    # Closed form (std, no floor: the step bound is proportional to s) and bisection (the
    # others); the bisection's 60 halvings leave s within 2^-60 of the largest fitting value.
    scen, nav = _seed4()
    err = PaperError(np.asarray(scen.controller.u_max), spread=spread, floor=floor)
    bound = StepBound(scen.world, 0.01, err)
    rng = np.random.default_rng(1)
    p = scen.world.sample_free(rng, 400, margin=1e-6)
    q = np.c_[p, rng.uniform(-np.pi, np.pi, 400)]
    u = rng.uniform(-1, 1, (400, 3)) * scen.controller.u_max
    out = bound.apply(q, u)
    allowed = FRACTION * scen.world.clearance(p)
    assert np.all(bound.step(out) <= allowed * (1 + 1e-12))
    kept = bound.step(u) <= allowed
    assert kept.any() and (~kept).any()
    assert np.array_equal(out[kept], u[kept])  # bit for bit where the bound holds
    s = np.linalg.norm(out, axis=1) / np.linalg.norm(u, axis=1)
    assert np.allclose(out, u * s[:, None], rtol=1e-12, atol=0)  # direction kept
    assert np.all(s <= 1)
    # not needlessly slow: a fraction 1e-9 larger would not fit (or s is 0 with a floor that
    # alone exceeds the allowance)
    grown = bound.step(u[~kept] * np.minimum(1.0, s[~kept] * (1 + 1e-9))[:, None])
    assert np.all((grown > allowed[~kept]) | (s[~kept] == 0))


def test_only_the_transformation_kind_is_bounded():
    # Rimon-Koditschek keeps the paper's law (its shipped runs stay bit for bit what they were).
    scen = scenario_from_dict(random_scenario(4))
    for law in ("favoured", "whole-space"):
        assert scen.make_controller(law, scen.with_k(4.0)).step_bound is None
        assert scen.make_controller(law, scen.transformation()).step_bound is not None
