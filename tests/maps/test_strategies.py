"""Drive strategies (stickslip_mj/maps/strategies.py): the rail, one flyback per cycle, the record.

The rail properties are checked on the generated channel voltages, also of a drive whose rail is
lifted (so nothing is clipped and what the strategy asks for is what comes out). The measured
comparison of the strategies is benchmarks/drive_strategies.py (docs/drive_strategies.md): on
this model the budget does not err less than superpose, so no test claims it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stickslip_mj.cli import main
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import shipped
from stickslip_mj.figures.errormap import plot_strategies
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap_result import ErrorMapResult
from stickslip_mj.maps.strategies import DRIVES, DriveStrategy, channel_peak, planner
from stickslip_mj.physics.drive import AXIS_ORDER, Drive, axis_weights
from stickslip_mj.physics.params import override

DT = 2e-6


@pytest.fixture(scope="module")
def inv(as_built):
    return InverseMap.for_model(as_built)


@pytest.fixture(scope="module")
def open_rail(as_built):
    # The rail lifted to 1000 V (above the largest sum, 150 V x (1 + sqrt(2)) on a tangential
    # channel) and the DAC off: the generated voltages are the strategy's own sum.
    p = override(as_built.preset, "robot.tube.rated_voltage=1000")
    return override(p, "amplifier.dac_bits=0")


def _request(inv, shares):
    return np.asarray(shares, float) * inv.u_limits


@settings(max_examples=30, deadline=None)
@given(shares=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
       drive=st.sampled_from(DRIVES))
def test_no_strategy_drives_a_channel_past_the_rail(as_built, inv, open_rail, shares, drive):
    robot = as_built.preset.robot
    rated = robot.tube.rated_voltage
    cmds = planner(inv, robot, drive).commands(_request(inv, shares))
    # 25 ms: at least one whole cycle of every stepping axis (50 Hz and up) and, for the
    # per-axis sawtooths, many of the meetings of their peaks.
    n = int(25e-3 / DT)
    drive_ = Drive(robot, as_built.preset.amplifier)
    real = drive_.generate(cmds, n, DT)
    # The drive clips at the rail and then rounds to the 16-bit DAC step, which can land half a
    # step (2.3 mV) above 150 V; the actuators' ctrlrange (+-rated, clamped by MuJoCo) takes
    # that off, so the tube never sees more than the rail.
    assert np.max(np.abs(real)) <= rated + drive_.lsb / 2
    m = as_built.model
    assert np.all(m.actuator_ctrllimited == 1)
    assert np.all(m.actuator_ctrlrange == [-rated, rated])
    if drive == "superpose" or np.count_nonzero(shares) < 2:
        return  # superpose clips; one axis alone is the inverse map's own (its stroke's end)
    # budget and vector never need the clip: their unclipped sum stays within the rail (to
    # the float rounding of a sum of three products, far below one 4.6 mV DAC step).
    free = Drive(open_rail.robot, open_rail.amplifier).generate(cmds, n, DT)
    assert np.max(np.abs(free)) <= rated * (1 + 1e-12)
    assert channel_peak(cmds, robot) <= rated * (1 + 1e-12)


def _flybacks(v: np.ndarray, ramp_step: float) -> list[int]:
    """Start sample of each flyback: runs of |dV| per step above twice the ramp's."""
    fast = np.abs(np.diff(v)) > 2 * ramp_step
    return [int(i) + 1 for i in np.flatnonzero(fast[1:] & ~fast[:-1])]


def test_vector_flies_back_once_per_cycle_on_every_channel(as_built, inv):
    robot = as_built.preset.robot
    u = _request(inv, (0.4, -0.3, 0.2))
    cmds = planner(inv, robot, "vector").commands(u)
    (f,) = {c.frequency for c in cmds.values()}
    assert all(c.sync for c in cmds.values()) and len(cmds) == 3
    ncyc = 6
    n = int(round(ncyc / f / DT))
    v = Drive(robot, as_built.preset.amplifier).generate(cmds, n, DT)
    starts = []
    for ch in range(6):
        peak = np.max(np.abs(v[:, ch]))
        if peak < 10.0:  # a channel the direction hardly uses; its DAC steps would count
            continue
        # The ramp moves 2 peak over (about) one period: per step 2 peak f dt.
        starts.append(_flybacks(v[:, ch], 2 * peak * f * DT / 0.9))
    assert len(starts) >= 4
    for s in starts:
        assert len(s) in (ncyc - 1, ncyc)  # one per cycle (the run may end mid-cycle)
        assert s == starts[0]  # the channels fly back together
    # superpose at the same request: three sawtooths at their own frequencies, so the channels
    # fly back at more instants than once per cycle. A channel's ramps move it by at most the
    # sum of the axes' ramp steps, sum_k 2 A_k |w_k,ch| f_k dt / ramp share (0.9 or more).
    sup = planner(inv, robot, "superpose").commands(u)
    vs = Drive(robot, as_built.preset.amplifier).generate(sup, n, DT)
    w = np.abs(axis_weights(robot))
    instants = set()
    for ch in range(6):
        ramp = sum(2 * c.amplitude * w[AXIS_ORDER.index(a), ch] * c.frequency * DT / 0.9
                   for a, c in sup.items())
        instants.update(_flybacks(vs[:, ch], ramp))
    assert len(instants) > ncyc + 1


def test_single_axis_requests_are_the_inverse_maps_own(as_built, inv):
    robot = as_built.preset.robot
    for u in (_request(inv, (0.5, 0, 0)), _request(inv, (0, 0, -0.9)),
              0.3 * inv.mode_switch * np.array([0, -1, 0])):
        base = inv.commands(u)
        for drive in DRIVES:
            assert planner(inv, robot, drive).commands(u) == base


def test_strategy_panels_share_levels_per_row():
    m = ErrorMapResult.load(shipped("errormap", "as-built", "x-theta"))
    out = plot_strategies([[m, m, m]], levels=6)
    assert out["axes"].shape == (1, 3)
    row = out["contours"][0]
    assert len(row) == 3 and all(np.array_equal(c.levels, row[0].levels) for c in row)
    top = float(np.max(m.error_norm(plane_only=True))) * 1e3
    assert row[0].levels[-1] == pytest.approx(top) and len(row[0].levels) == 6
    assert out["axes"][0, 0].get_title().startswith("superpose:")


def test_unknown_drive_is_refused_in_one_line(as_built, inv):
    with pytest.raises(UserError, match="drive 'mixed' is not accepted; accepted: superpose"):
        planner(inv, as_built.preset.robot, "mixed")
    assert planner(inv, as_built.preset.robot, DriveStrategy.BUDGET).strategy.value == "budget"


def test_errormap_cli_records_the_drive(tmp_path, capsys):
    out = tmp_path / "em"
    rc = main(["errormap", "--preset", "as-built", "--plane", "xy", "--grid", "2",
               "--axis-points", "2", "--drive", "vector", "--out", str(out), "--json",
               "--nthread", "2"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["drive"] == "vector"
    res = ErrorMapResult.load(out / "errormap.npz")
    assert res.drive == "vector" and res.provenance["drive"] == "vector"


def test_errormap_file_refuses_an_unknown_drive(tmp_path):
    path = shipped("errormap", "as-built", "x-theta")
    assert ErrorMapResult.load(path).drive == "superpose"  # written before the record
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    head = json.loads(str(arrays.pop("header")))
    head["provenance"]["drive"] = "mixed"
    bad = tmp_path / "e.npz"
    np.savez(bad, header=np.array(json.dumps(head)), **arrays)
    with pytest.raises(UserError, match="provenance.drive = 'mixed' is not one of"):
        ErrorMapResult.load(bad)
