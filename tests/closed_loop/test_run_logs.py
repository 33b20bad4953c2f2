"""The kinematic run's log goes through the one data-file schema (issue 26 item 3).

``stickslip navigate --model kinematic`` writes its log (one robot, or a team) through
:mod:`stickslip_mj.closed_loop.logs` with a versioned header, as the physics control logs are;
reading it back checks every field, and ``render`` given any log the command writes names what
the file is (never "corrupt").
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stickslip_mj import cli
from stickslip_mj.closed_loop.logs import VERSION, read_kinematic_log, write_kinematic_log
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import read_npz, write_npz

ROOT = Path(__file__).resolve().parents[2]


def _navigate(tmp_path: Path, capsys, scenario: str, replace: tuple[str, str]) -> tuple[dict, Path]:
    text = (ROOT / "scenarios" / f"{scenario}.toml").read_text()
    assert replace[0] in text
    path = tmp_path / f"{scenario}.toml"
    path.write_text(text.replace(*replace))  # a short run: the log, not the motion, is tested
    rc = cli.main(["navigate", "--model", "kinematic", "--scenario", str(path), "--out",
                   str(tmp_path / "out"), "--no-figures", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    return out, Path(out["trajectory"])


def _render_refuses(capsys, tmp_path: Path, log: Path, needle: str) -> None:
    rc = cli.main(["render", str(log), "--no-video", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert needle in err and "corrupt" not in err


def test_one_robot_log_is_schema_checked_with_a_versioned_header(tmp_path, capsys):
    out, log = _navigate(tmp_path, capsys, "short", ("t_end = 3.0", "t_end = 0.1"))
    data = read_kinematic_log(log)
    assert data.header["format"] == "stickslip_mj.kinematic_run"
    assert data.header["version"] == VERSION and "engine" in data.header
    assert data.header["summary"]["final_distance_m"] == out["final_distance_m"]
    assert data.arrays["q"].shape == (len(data.arrays["t"]), 3)
    _render_refuses(capsys, tmp_path, log, "the log of a kinematic run")
    # A team reader refuses a one-robot log by its format.
    with pytest.raises(UserError, match="kinematic_run"):
        read_kinematic_log(log, team=True)


def test_team_log_is_schema_checked(tmp_path, capsys):
    out, log = _navigate(tmp_path, capsys, "swap3", ("t_end = 30.0", "t_end = 0.1"))
    data = read_kinematic_log(log, team=True)
    assert data.header["format"] == "stickslip_mj.kinematic_team_run"
    assert len(data.header["summary"]["robots"]) == 3
    assert data.arrays["q"].shape[1:] == (3, 3) and data.arrays["pairs"].shape == (3, 2)
    _render_refuses(capsys, tmp_path, log, "the log of a kinematic team run")


def test_a_bad_value_is_neither_written_nor_read(tmp_path):
    n = 4
    arrays = dict(t=np.arange(n) * 0.01, q=np.zeros((n, 3)), u=np.zeros((n, 3)),
                  error=np.zeros((n, 3)), direction=np.zeros(n, int), distance=np.ones(n) * 0.01,
                  clearance=np.ones(n) * 0.01, goal=np.zeros(3))
    path = write_kinematic_log(tmp_path / "ok.npz", arrays, {"final_distance_m": 0.01})
    assert read_kinematic_log(path).arrays["q"].shape == (n, 3)
    bad = dict(arrays, q=np.full((n, 3), np.nan))
    with pytest.raises(UserError, match="'q'"):
        write_kinematic_log(tmp_path / "bad.npz", bad, {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.npz"]  # nothing half-written
    # Edited past the writer (as a user or a crash would): the reader names the entry.
    raw = read_npz(path, what="log", format="stickslip_mj.kinematic_run", version=VERSION)
    write_npz(path, raw.header["format"], VERSION, raw.header,
              dict(raw.arrays, distance=-np.ones(n)))
    with pytest.raises(UserError, match="'distance'"):
        read_kinematic_log(path)
