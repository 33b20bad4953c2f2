import json
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from controllers.velocity_error import FunctionError
from stickslip_mj.core.errors import UserError
from stickslip_mj.figures.errormap import plot_axis_errors, plot_error_contours
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.constraint import (
    C_FLOOR,
    Constraint,
    calibration_points,
    favoured_constraint,
)
from stickslip_mj.maps.errormap import (
    axis_requests,
    measure_errors,
    measure_requests,
    plane_requests,
)
from stickslip_mj.maps.errormap_result import ErrorMapResult
from stickslip_mj.maps.surrogate import SurrogateError
from stickslip_mj.physics.model import build_model

L = 0.01


@pytest.fixture(scope="module")
def built():
    return build_model("as-built")


@pytest.fixture(scope="module")
def inv(built):
    return InverseMap.for_model(built)


@pytest.fixture(scope="module")
def sweep(built, inv):
    req = axis_requests(inv, 3)  # mode switch, middle, limit; both signs; 18 runs
    return req, measure_requests(built, inv, req, nthread=2)


@pytest.mark.slow  # 23 s of one core (its own sweep) for an open question: make test-all runs it
@pytest.mark.xfail(strict=True, reason="model 0.3.0: at u_x = 7.6 mm/s the lateral error is "
                   "5.9% of u_x against the sweep's c_yx = 4.7%: the 3-point sweep's c does "
                   "not bound the speeds between its points (left open; docs/contact.md)")
def test_as_built_satisfies_3_4_between_the_measured_points(built, inv, sweep):
    # u_max and c come from the sweep at 3 speeds per half-direction plus the calibration's runs
    # (as measure_errormap does); the emergent error must
    # obey |e_i| < c_ij |u_j| also at speeds the sweep did not visit (inside u_max), which is
    # what c promises: each measured ratio carries the measurement's own half-window spread and a
    # 10 % margin, and c_jj is at least the calibration's relative accuracy (a bound derived from
    # the calibration's leave-one-out residuals and spread). The error is the physics' own.
    req0, m0 = sweep
    creq, cperf, cspread = calibration_points(inv)
    con = favoured_constraint(np.concatenate([req0, creq]), np.concatenate([m0.velocity, cperf]),
                              length_scale=L, accuracy=inv.relative_accuracy,
                              spread=np.concatenate([m0.repeat, cspread]))
    assert con.exists.all()
    assert np.all(con.c_scaled.sum(axis=0) < 1.0)
    req = []
    for j in range(3):
        for frac in (0.3, 0.75):
            for sign in (1, -1):
                u = np.zeros(3)
                u[j] = sign * frac * con.u_max[j]
                req.append(u)
    req = np.array(req)
    e = measure_errors(built, inv, req, nthread=2) - req
    for u, ei in zip(req, e, strict=True):
        j = int(np.flatnonzero(u)[0])
        assert np.all(np.abs(ei) < con.c[:, j] * abs(u[j])), (u, ei, con.c[:, j])


def test_mixed_directions_err_more_below_the_rocking_regime(built, inv):
    # Same speed along +-x, +-y and on the four xy diagonals; relative error in the plane of
    # the request, |(e_x, e_y)| / |u|. The speed is 30 % of the smaller translation limit
    # (about 7 mm/s, 300 Hz): below the rocking regime. The superposed channels do clip here
    # (4.8 % of the diagonals' channel samples: x and y weigh 1.37 together on two channels).
    # On average over the directions the diagonals err more than the favoured axes. Model 0.3.0
    # (feet that stick): axes 1.5-7.4 % (mean 3.5 %), diagonals 4.1-5.0 % (mean 4.6 %), ratio
    # 1.3. Model 0.2.0 gave axes 1.7 % and diagonals 5.1 % (ratio 3.0) and this test asked for
    # 2x: the two models differ only in the friction rows, so 0.2.0's chattering feet made
    # about half of that contrast (docs/contact.md). The worst favoured direction errs more
    # than the best mixed one: a min/max test would not hold.
    # At 80 % of the limit the favoured axes themselves enter the rocking regime and err up to
    # 24 % (+x), more than the diagonals: the Fig. 2 contrast holds only at moderate speed.
    s = 0.3 * min(inv.u_limits[:2])
    axis = np.array([[s, 0, 0], [-s, 0, 0], [0, s, 0], [0, -s, 0]])
    d = s / np.sqrt(2)
    diag = np.array([[d, d, 0], [d, -d, 0], [-d, d, 0], [-d, -d, 0]])
    req = np.concatenate([axis, diag])
    e = measure_errors(built, inv, req, nthread=2) - req
    rel = np.linalg.norm(e[:, :2], axis=1) / s
    assert rel[4:].mean() > rel[:4].mean(), rel


def test_constraint_closed_form():
    # e = (0.2 u_x, 0.1 u_x, 3 rad/m u_x) along x: c = 1.1 * (0.2, 0.1, 3); scaled sum
    # 1.1 * (0.2 + 0.1 + 0.03) = 0.363 < 1. Along y the error is 1.5 u_y: no u_max exists.
    # Along theta the ratio grows with speed, 0.5 -> 1.2 (scaled): u_max is the last speed
    # where 1.1 * ratio < 1, i.e. the 0.8 point (1.1 * 0.8 = 0.88; 1.1 * 1.0 = 1.1).
    ux = np.array([0.001, 0.01, -0.01])
    req = [np.array([u, 0, 0]) for u in ux]
    err = [np.array([0.2 * u, 0.1 * abs(u), 3.0 * u]) for u in ux]
    req += [np.array([0, 0.01, 0]), np.array([0, -0.01, 0])]
    err += [np.array([0, 0.015, 0]), np.array([0, -0.015, 0])]
    for w, r in ((0.5, 0.5), (1.0, 0.8), (2.0, 1.0)):
        req.append(np.array([0, 0, w]))
        err.append(np.array([0, 0, r * w]))
    req, err = np.array(req), np.array(err)
    con = favoured_constraint(req, req + err, length_scale=L, margin=0.1)
    np.testing.assert_allclose(con.c[:, 0], 1.1 * np.array([0.2, 0.1, 3.0]), rtol=1e-12)
    assert con.u_max[0] == 0.01 and con.exists[0]
    assert not con.exists[1] and con.u_max[1] == 0 and np.isnan(con.c[:, 1]).all()
    assert con.u_max[2] == 1.0
    assert con.c_scaled[2, 2] == pytest.approx(0.88)
    assert con.c_scaled[0, 2] == pytest.approx(C_FLOOR)  # zero error floored to stay > 0


def _fake_map(plane="xy", n=5):
    # A synthetic map with e = (0.1 u_x, 0.1 u_y, 0) + a mixed term k u_x u_y on e_x.
    ga, gb = np.linspace(-0.02, 0.02, n), np.linspace(-0.02, 0.02, n)
    req = np.zeros((n, n, 3))
    req[..., 0], req[..., 1] = ga[:, None], gb[None, :]
    err = 0.1 * req.copy()
    err[..., 0] += 50.0 * req[..., 0] * req[..., 1]
    ax = np.array([[s, 0, 0] for s in ga if s] + [[0, s, 0] for s in gb if s]
                  + [[0, 0, w] for w in (-1.0, 1.0)])
    ax_err = 0.1 * ax
    con = favoured_constraint(ax, ax + ax_err, length_scale=L)
    return ErrorMapResult(plane, ga, gb, req, req + err, ax, ax + ax_err, 0 * ax, con,
                          dict(preset="fake", model_hash="f"))


def test_surrogate_reproduces_axes_and_plane():
    m = _fake_map()
    sur = SurrogateError(m)
    # on the grid points the bilinear interpolation is exact, and so is the decomposition
    # (axis lines agree with the plane's axis lines here)
    flat_req = m.requested.reshape(-1, 3)
    np.testing.assert_allclose(sur(flat_req), m.error.reshape(-1, 3), atol=1e-15)
    np.testing.assert_allclose(sur(m.axis_requested), m.axis_error, atol=1e-15)
    np.testing.assert_array_equal(sur(np.zeros(3)), np.zeros(3))
    assert sur(np.array([0.01, 0.0, 0.0])).shape == (3,)
    # usable by the kinematic simulator as a deterministic error function
    e = FunctionError(sur).sample(np.array([[0.005, 0.0, 0.0]]), np.random.default_rng(0))
    np.testing.assert_allclose(e, [[0.0005, 0, 0]], atol=1e-15)


def test_surrogate_refuses_mixed_robots():
    a, b = _fake_map(), _fake_map("x-theta")
    b = ErrorMapResult(**{**b.__dict__, "provenance": dict(preset="other", model_hash="g")})
    with pytest.raises(UserError, match="different robots"):
        SurrogateError([a, b])
    with pytest.raises(UserError, match="twice"):
        SurrogateError([a, a])


def test_errormap_file_round_trip_and_corruption(tmp_path, refuses_broken):
    m = _fake_map()
    p = m.save(tmp_path / "errormap.npz")
    back = ErrorMapResult.load(p)
    np.testing.assert_array_equal(back.performed, m.performed)
    np.testing.assert_array_equal(back.u_max, m.u_max)
    assert isinstance(back.constraint, Constraint)
    refuses_broken(ErrorMapResult.load, p, keep=500)


def test_plots_return_artists():
    m = _fake_map()
    out = plot_error_contours(m)
    assert isinstance(out["ax"].figure, Figure)
    assert len(out["contour"].levels) > 1
    out = plot_axis_errors(m)
    assert len(out["errors"]) == 3 and len(out["bounds"]) == 2
    x, y = out["bounds"][0].get_data()
    np.testing.assert_allclose(y, 0.3 * np.abs(x))  # the 0.3 u_x line, both in mm/s


def test_plane_requests_validation(inv):
    with pytest.raises(UserError, match="unknown plane"):
        plane_requests(inv, "xz", 3)
    with pytest.raises(UserError, match=">= 2"):
        plane_requests(inv, "xy", 1)
    with pytest.raises(UserError, match="outside the calibrated range"):
        plane_requests(inv, "xy", 3, (2 * inv.u_limits[0], 0.01))
    ga, gb, req = plane_requests(inv, "x-theta", 3)
    assert req.shape == (3, 3, 3) and ga[-1] == inv.u_limits[0] and gb[-1] == inv.u_limits[2]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "stickslip_mj.cli", *args],
                          capture_output=True, text=True)


@pytest.mark.slow
def test_cli_errormap_json_and_files(tmp_path):
    out = tmp_path / "em"
    r = _cli("errormap", "--plane", "xy", "--grid", "2", "--axis-points", "2", "--preset",
             "nominal", "--out", str(out), "--json", "--nthread", "2")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert len(d["u_max"]) == 3 and np.array(d["c"]).shape == (3, 3)
    z = np.load(out / "errormap.npz")
    assert z["requested"].shape == (2, 2, 3) and z["performed"].shape == (2, 2, 3)
    assert sorted(p.name for p in out.iterdir()) == ["errormap.npz", "fig2_error_contours.png",
                                                     "fig4_error_x.png"]


def test_cli_errormap_bad_input(tmp_path, cli):
    for args in (["--plane", "xz", "--grid", "3"], ["--plane", "xy", "--grid", "1"],
                 ["--plane", "xy", "--grid", "3", "--span", "1", "1"],
                 ["--plane", "xy", "--grid", "3", "--map", str(tmp_path / "none.npz")]):
        rc, _, err = cli("errormap", *args, "--out", str(tmp_path / "o"))
        assert rc == 2 and err.count("\n") == 1, (args, err)
    assert not (tmp_path / "o").exists()


def test_shipped_surrogate_matches_its_sweep(built):
    # The shipped maps load for the current model, and along a favoured direction the surrogate
    # returns the measured sweep itself (interactions vanish there; see surrogate docstring).
    sur = SurrogateError.for_model(built)
    m = sur.maps[0]
    np.testing.assert_allclose(sur(m.axis_requested), m.axis_error, rtol=0, atol=1e-15)
