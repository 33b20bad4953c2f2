"""The steady-motion measurement (stickslip_mj.maps.measure): window, result, batching, timing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stickslip_mj.maps.measure as measmod
from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import SCAN_RATE, InverseMap
from stickslip_mj.maps.locomotion import DriveSetting
from stickslip_mj.maps.measure import Measured, Timing, averaging_window, measure, steady_motion
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand
from stickslip_mj.physics.sim import run_open_loop

SHORT = Timing(soft_start=0.002, settle=0.0, window=0.006)  # a few thousand steps per run
FIELDS = ("velocity", "velocity_world", "step_per_cycle", "max_lift", "repeat")


def stepping(f: float, a: float = 150.0, direction: int = 1) -> AxisCommand:
    return AxisCommand.stepping(f, a, direction)


@settings(max_examples=200, deadline=None)
@given(f_slow=st.floats(10.0, 2000.0), ratio=st.floats(1.0, 5.0), window=st.floats(1e-3, 0.2))
def test_window_holds_whole_cycles_of_the_slowest_stepping_axis(f_slow, ratio, window):
    t = Timing(soft_start=0.03, settle=0.04, window=window)
    cmds = {Axis.X: stepping(f_slow * ratio), Axis.Y: stepping(f_slow, 90.0, -1),
            Axis.THETA: AxisCommand.scanning(500.0)}
    start, mid = averaging_window(cmds, t)
    end = t.duration
    if f_slow * window + 1e-9 < 2:  # fewer than two whole cycles: the plain window
        assert (start, mid) == (end - window, end - window / 2)
        return
    # (end - start) * f is a whole number up to the rounding of end - k/f: a few ulp of end
    # (<= 0.3 s, ulp 5.6e-17) times f (<= 2000 Hz), ~1e-12; 1e-9 is far above that.
    n = (end - start) * f_slow
    k = round(n)
    assert abs(n - k) < 1e-9
    assert 2 <= k <= f_slow * window + 1e-9 < k + 1  # the most whole cycles that fit
    assert abs((end - mid) * f_slow - k // 2) < 1e-9  # the halves are whole cycles too
    assert start < mid < end


def test_window_ignores_axes_that_do_not_step():
    t = Timing()  # 40 ms window
    end = t.duration
    # 280 Hz: 11.2 cycles fit, so 11; the second half holds 5, the first 6.
    assert averaging_window({Axis.Y: stepping(280.0)}, t) == (end - 11 / 280, end - 5 / 280)
    # A 0 V sawtooth and a scanning axis have no cycles to resolve.
    mixed = {Axis.X: stepping(50.0, 0.0), Axis.Y: stepping(280.0),
             Axis.THETA: AxisCommand.scanning(-300.0)}
    assert averaging_window(mixed, t) == (end - 11 / 280, end - 5 / 280)
    plain = (end - t.window, end - t.window / 2)
    assert averaging_window({a: AxisCommand.scanning(0.0) for a in AXIS_ORDER}, t) == plain
    assert averaging_window({}, t) == plain


def test_result_rows_repeatability_and_step(nominal):
    cmds = [{Axis.X: stepping(500.0)}, {Axis.THETA: stepping(400.0, 150.0, -1)},
            {Axis.X: stepping(500.0), Axis.Y: stepping(300.0)}, {Axis.Y: AxisCommand.scanning(1e3)}]
    trajs = run_open_loop(nominal, cmds, SHORT.duration, soft_start=SHORT.soft_start, nthread=2)
    m = steady_motion(cmds, trajs, SHORT)
    n = len(cmds)
    assert [getattr(m, f).shape for f in FIELDS] == [(n, 3), (n, 3), (n,), (n,), (n, 3)]
    for i, (c, tr) in enumerate(zip(cmds, trajs, strict=True)):
        start, mid = averaging_window(c, SHORT)
        first = tr.window(start, mid).mean_velocity_body()
        second = tr.window(mid, None).mean_velocity_body()
        np.testing.assert_array_equal(m.repeat[i], np.abs(first - second))
        np.testing.assert_array_equal(m.velocity[i], tr.window(start, None).mean_velocity_body())
        assert m.max_lift[i] == np.max(tr.height) - tr.height[0] >= 0.0
    # Step per cycle: the one stepping axis's velocity over its frequency (rad for theta);
    # undefined for two stepping axes or none.
    assert m.step_per_cycle[0] == m.velocity[0, 0] / 500.0 and m.step_per_cycle[0] > 0
    assert m.step_per_cycle[1] == m.velocity[1, 2] / 400.0 and m.step_per_cycle[1] < 0
    assert np.isnan(m.step_per_cycle[2:]).all()


@pytest.mark.parametrize("preset", ["nominal", "as-built"])
def test_zero_drive_reads_standstill(preset, request):
    built = request.getfixturevalue(preset.replace("-", "_"))
    r = built.preset.robot
    m = measure(built, [{}, {a: AxisCommand.scanning(0.0) for a in AXIS_ORDER}], nthread=2)
    # With no drive the feet carry no tangential load: the body only creeps while the soft
    # contacts relax from the settled rest state (measured over this window: 0.73 um/s nominal,
    # 0.18 um/s as-built, decaying with ~0.25 s). The slowest motion this measurement
    # calibrates is scanning at SCAN_RATE: the tip moves stroke / (2 * rated) per volt, so
    # 74 um/s. The zero drive must read below 2% of that (1.5 um/s), so that its creep biases
    # the scanning gains by less than 2%; theta counts as foot arc at the leg radius.
    scan = SCAN_RATE * r.stroke / (2 * r.tube.rated_voltage)
    lever = np.array([1.0, 1.0, r.leg_radius])
    for field in ("velocity", "velocity_world", "repeat"):
        assert np.all(np.linalg.norm(getattr(m, field) * lever, axis=1) < 0.02 * scan), field
    np.testing.assert_array_equal(m.velocity[0], m.velocity[1])  # no axis commanded = all idle
    assert np.isnan(m.step_per_cycle).all()


def test_batching_does_not_change_results(nominal, as_built, monkeypatch):
    # Runs are independent: batches of one give the same bits as one batch, for one model or
    # one model per drive, and the progress reaches 1 without going back.
    cmds = [{Axis.X: stepping(500.0)}, {Axis.X: stepping(500.0), Axis.Y: stepping(300.0, 90.0)},
            {Axis.THETA: AxisCommand.scanning(-800.0)}]
    models = [nominal, as_built, nominal]
    shares = []
    together = [measure(nominal, cmds, timing=SHORT, nthread=2),
                measure(models, cmds, timing=SHORT, nthread=2, progress=shares.append)]
    monkeypatch.setattr(measmod, "BATCH", 1)
    split_shares = []
    apart = [measure(nominal, cmds, timing=SHORT, nthread=2),
             measure(models, cmds, timing=SHORT, nthread=2, progress=split_shares.append)]
    for a, b in zip(together, apart, strict=True):
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert not np.array_equal(together[0].velocity[1], together[1].velocity[1])  # as-built
    for s in (shares, split_shares):
        assert np.all(np.diff(s) >= 0) and s[-1] == pytest.approx(1.0)


def test_any_mapping_of_commands_measures_the_same(nominal):
    setting = DriveSetting.single(Axis.Y, 600.0, 120.0, -1)
    a = measure(nominal, [setting], timing=SHORT, nthread=1)
    b = measure(nominal, [{Axis.Y: stepping(600.0, 120.0, -1)}], timing=SHORT, nthread=1)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_empty_batch():
    m = measure([], [], timing=SHORT)
    assert isinstance(m, Measured) and m.velocity.shape == (0, 3) and m.step_per_cycle.shape == (0,)


def test_default_timing_is_the_shipped_maps(nominal, as_built):
    # The shipped inverse maps record the timing they were measured with; the default must be
    # it, or a default measurement would not be comparable with the maps.
    for built in (nominal, as_built):
        assert InverseMap.for_model(built).calibration.timing == Timing()
    assert Timing().duration == pytest.approx(0.11, abs=1e-15)


@pytest.mark.parametrize("kw,needle", [
    (dict(window=0.0), "window = 0.0"), (dict(window=-0.01), "window = -0.01"),
    (dict(settle=-1e-3), "settle = -0.001"), (dict(soft_start=math.nan), "soft_start = nan"),
    (dict(window=math.inf), "window = inf"), (dict(settle="0.1"), "settle = '0.1'"),
])
def test_timing_refuses_values_no_run_can_have(kw, needle):
    with pytest.raises(UserError, match=needle):
        Timing(**kw)
