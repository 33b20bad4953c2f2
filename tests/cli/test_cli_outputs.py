"""The commands' shared checks and outputs: argument bounds, output sets, JSON, exit statuses."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from controllers import ScenarioError
from controllers.kinematic import MAX_STEPS, step_count
from stickslip_mj import cli
from stickslip_mj.cli import _args
from stickslip_mj.cli import navigate as navigate_cmd
from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.core.outputs import json_text, output_set
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import check_record_size, memory_limit, record_values

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "scenarios" / "short.toml"


def _everything(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def test_output_set_into_a_new_folder_appears_whole_or_not_at_all(tmp_path):
    target = tmp_path / "a" / "b" / "out"
    with output_set(target) as stage:
        (stage / "one.txt").write_text("1")
        (stage / "two.txt").write_text("2")
        assert not target.exists()  # nothing in place until the block ends
    assert _everything(tmp_path) == {"a", "a/b", "a/b/out", "a/b/out/one.txt", "a/b/out/two.txt"}
    with pytest.raises(KeyboardInterrupt), output_set(tmp_path / "c" / "out") as stage:
        (stage / "one.txt").write_text("1")
        raise KeyboardInterrupt
    assert not (tmp_path / "c").exists()  # the folders made for it are gone too


def test_output_set_into_an_existing_folder_keeps_it_as_it_was_on_failure(tmp_path):
    (tmp_path / "old.txt").write_text("old")
    (tmp_path / "two.txt").write_text("old two")
    with pytest.raises(RuntimeError), output_set(tmp_path) as stage:
        (stage / "two.txt").write_text("new two")
        raise RuntimeError("boom")
    assert _everything(tmp_path) == {"old.txt", "two.txt"}
    assert (tmp_path / "two.txt").read_text() == "old two"
    with output_set(tmp_path) as stage:
        (stage / "two.txt").write_text("new two")
    assert _everything(tmp_path) == {"old.txt", "two.txt"}
    assert (tmp_path / "two.txt").read_text() == "new two"


def test_output_set_refuses_a_file_target_and_a_name_taken_by_a_folder(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UserError, match="existing file"), output_set(tmp_path / "afile"):
        pass
    (tmp_path / "taken.png").mkdir()
    with pytest.raises(UserError, match="existing folder"), output_set(tmp_path) as stage:
        (stage / "fine.txt").write_text("1")
        (stage / "taken.png").write_text("2")
    assert _everything(tmp_path) == {"afile", "taken.png"}  # nothing was moved in


def test_json_refuses_non_finite_numbers_naming_them():
    assert json.loads(json_text({"a": [1.0, {"b": 2}]})) == {"a": [1.0, {"b": 2}]}
    for bad, where in (({"v": [0.0, math.nan]}, "v[1]"), ({"a": {"b": -math.inf}}, "a.b")):
        with pytest.raises(SimulationError, match=re.escape(f"result {where} is")):
            json_text(bad)


@pytest.mark.parametrize("value,needle", [
    ("nan", "--x 'nan' is not accepted"), (math.inf, "--x inf"), (-1.0, "finite value > 0"),
    ("abc", "'abc'"), (2e3, "<= 1000"),
])
def test_number_refusals_name_the_option_the_value_and_the_bounds(value, needle):
    with pytest.raises(UserError, match=re.escape(needle)):
        _args.number("--x", value, low=0.0, low_open=True, high=1000.0)


def test_integer_and_output_path_checks(tmp_path):
    assert _args.integer("--n", "7", low=2, high=8) == 7
    for bad in ("1.5", "nan", "1" + "0" * 30, 1, True):
        with pytest.raises(UserError, match="--n"):
            _args.integer("--n", bad, low=2, high=8)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir.npz").mkdir()
    with pytest.raises(UserError, match="existing folder"):
        _args.output_file("--out", tmp_path / "adir.npz", suffix=".npz")
    with pytest.raises(UserError, match="ending in .npz"):
        _args.output_file("--out", tmp_path / "x.txt", suffix=".npz")
    with pytest.raises(UserError, match="is a file, not a folder"):
        _args.output_file("--out", tmp_path / "afile" / "x.npz", suffix=".npz")
    with pytest.raises(UserError, match="existing file"):
        _args.output_dir("--out", tmp_path / "afile")
    with pytest.raises(UserError, match="cannot write in '/proc'"):
        _args.output_dir("--out", "/proc/stickslip-test")
    with pytest.raises(UserError, match="give a folder"):
        _args.output_dir("--out", "")
    assert _args.output_dir("--out", tmp_path / "new" / "deep") == tmp_path / "new" / "deep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.npz", "afile"]  # probes gone


def test_drive_frequency_bounds_come_from_the_timestep_and_the_duration():
    # 20 timesteps of 2 us per cycle at most 25 kHz; one cycle in 2 ms at least 500 Hz.
    assert _args.drive_frequency("--f", 500.0, timestep=2e-6, duration=2e-3) == 500.0
    assert _args.drive_frequency("--f", 25e3, timestep=2e-6, duration=2e-3) == 25e3
    for bad in (499.0, 25001.0, 1e-300, 0.0, math.nan):
        with pytest.raises(UserError, match="from 500 to 25000 Hz"):
            _args.drive_frequency("--f", bad, timestep=2e-6, duration=2e-3)
    with pytest.raises(UserError, match="--duration 1e-12 s"):
        _args.drive_frequency("--f", 800.0, timestep=2e-6, duration=1e-12)


def test_the_memory_estimate_refuses_a_run_too_large_with_its_size():
    model = build_model("as-built").model
    values = record_values(model, contacts=True)
    # Just under and just over the limit: 8 bytes x samples x values x runs.
    samples = memory_limit() / (8.0 * values * 2)
    check_record_size(model, nsim=2, nstep=(samples * 0.99 - 1) * 5, record_every=5,
                      contacts=True)
    with pytest.raises(UserError, match=r"samples x \d+ values x 2 simulation\(s\) need .* GB"):
        check_record_size(model, nsim=2, nstep=(samples * 1.01) * 5, record_every=5,
                          contacts=True)
    for nstep in (math.inf, math.nan):
        with pytest.raises(UserError, match="too long to record"):
            check_record_size(model, nsim=1, nstep=nstep, record_every=5, contacts=False)


def test_kinematic_step_count_bound():
    assert step_count(0.01, 3.0) == 300
    assert step_count(1.0, MAX_STEPS) == MAX_STEPS
    for dt, t_end in ((1.0, MAX_STEPS + 1.0), (1e-300, 1e12), (5e-324, 1.0)):
        with pytest.raises(ScenarioError, match="too long a run"):
            step_count(dt, t_end)


@pytest.mark.parametrize("raised,status,text", [
    (UserError("bad value"), 2, "stickslip navigate: error: bad value\n"),
    (ScenarioError("bad\nscenario"), 2, "stickslip navigate: error: bad scenario\n"),
    (MemoryError(), 2, "stickslip navigate: error: out of memory"),
    (SimulationError("diverged"), 3, "stickslip navigate: simulation failed: diverged\n"),
    (KeyboardInterrupt(), 130, "stickslip navigate: interrupted\n"),
    (cli.Terminated(), 143, "stickslip navigate: terminated\n"),
])
def test_exit_statuses(monkeypatch, capsys, raised, status, text):
    def failing(args):
        raise raised

    monkeypatch.setattr(navigate_cmd, "run", failing)
    assert cli.main(["navigate", "--scenario", str(SHORT)]) == status
    err = capsys.readouterr().err
    assert err.startswith(text) and err.count("\n") == 1


def test_sigterm_raises_terminated_inside_a_command(monkeypatch, capsys):
    import os
    import signal

    def terminated(args):
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not interrupt the command")

    monkeypatch.setattr(navigate_cmd, "run", terminated)
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["navigate", "--scenario", str(SHORT)]) == 143
    assert capsys.readouterr().err == "stickslip navigate: terminated\n"
    assert signal.getsignal(signal.SIGTERM) == before  # the handler is the caller's again
