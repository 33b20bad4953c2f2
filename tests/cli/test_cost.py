"""Cost guards of the heavy commands (issue 26 item 2): the estimate printed, an absurd one refused.

The estimate is simulated seconds x SIM_COST_S over the cores used; each command's count of
runs is checked against the formula, and every command refuses before any work (nothing
written) when the estimate is over an hour and --allow-long is not given.
"""

from __future__ import annotations

import pytest

from stickslip_mj import cli
from stickslip_mj.cli import _cost
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.sweep import Scheduler
from stickslip_mj.maps.measure import Timing


def _refused(capsys, argv: list[str], *needles: str) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


def test_the_estimate_and_its_refusal(capsys):
    # 100 runs of one measurement duration on one core: over a minute, printed.
    sim = _cost.simulated_seconds(100, 2.0)
    assert sim == pytest.approx(100 * Timing().duration + 2.0)
    line = _cost.guard("job", sim, 1, allow_long=False, fix="lower it")
    wall = sim * _cost.SIM_COST_S
    assert wall > _cost.NOTE_S and line.startswith("estimate: job: ")
    assert f"about {wall / 60:.3g} min" in line
    _cost.say(line)
    assert capsys.readouterr().err == line + "\n"
    # Under a minute: nothing to print, so a later refusal stays one line.
    assert _cost.guard("job", 1.0, 1, allow_long=False, fix="") is None
    hours = 2 * _cost.MAX_COST_S / _cost.SIM_COST_S  # two hours on one core
    with pytest.raises(UserError, match="over 1 h; lower it, or give --allow-long"):
        _cost.guard("job", hours, 1, allow_long=False, fix="lower it")
    assert _cost.guard("job", hours, 1, allow_long=True, fix="", quiet=True) is None
    assert _cost.guard("job", hours, 1, allow_long=True, fix="").startswith("estimate:")


def test_cores():
    assert _cost.cores(Scheduler(nthread=3), 10) == 3
    assert _cost.cores(Scheduler(nthread=3), 2) == 2  # no more cores than tasks
    assert _cost.cores(Scheduler(kind="local", workers=4), 10) == 4
    assert _cost.cores(Scheduler(kind="address", address="tcp://h:8786"), 10) == 1


def test_run_counts_match_the_calibration_and_the_axes():
    # calibrate: a stepping run per frequency and one scanning run, per half-direction.
    assert _cost.calibration_runs(10) == 66 and _cost.axis_runs(6) == 36  # docs/study.md: 102


def test_a_study_of_100_robots_is_refused_before_it_starts(tmp_path, capsys):
    _refused(capsys, ["study", "--robots", "100", "--out", str(tmp_path / "o")],
             "study of 100 robots", "--allow-long", "h (CPU time, +-20 %)")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [
    ["calibrate", "--grid", "2", "--nthread", "1"],
    ["calibrate", "--space", "whole", "--nthread", "1"],
    ["errormap", "--plane", "xy", "--grid", "3", "--nthread", "1"],
])
def test_every_command_refuses_an_absurd_estimate(tmp_path, capsys, monkeypatch, argv):
    # A cost per simulated second that makes even the smallest job absurd: the refusal comes
    # before any run (a real run of these is minutes; this test is the imports' seconds).
    monkeypatch.setattr(_cost, "SIM_COST_S", 1e6)
    out = tmp_path / ("m.npz" if argv[0] == "calibrate" else "o")
    _refused(capsys, [*argv, "--out", str(out)], "--allow-long", "runs)")
    assert not out.exists()
