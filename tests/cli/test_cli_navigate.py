"""The ``stickslip navigate`` subcommand: JSON summary, files written, bad input in one line."""

import json
from pathlib import Path

import numpy as np
import pytest

from stickslip_mj.cli import main

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "scenarios" / "short.toml"


@pytest.mark.parametrize("controller", ["favoured", "whole-space"])
def test_json_summary_and_files(tmp_path, capsys, controller):
    rc = main(["navigate", "--model", "kinematic", "--controller", controller,
               "--scenario", str(SHORT), "--seed", "3", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("final_distance_m", "min_clearance_m", "time_to_100um_s", "collided"):
        assert key in out
    assert out["collided"] is False and out["seed"] == 3 and out["min_clearance_m"] > 0
    assert out["time_to_100um_s"] is None  # 3 s at <= 10 mm/s cannot cover 40 mm
    data = np.load(out["trajectory"])
    assert data["q"].shape == (301, 3) and data["t"][-1] == pytest.approx(3.0)
    assert np.linalg.norm(data["q"][-1, :2] - data["goal"][:2]) == pytest.approx(
        out["final_distance_m"], rel=1e-12)
    assert len(out["figures"]) == 3 and all(Path(f).stat().st_size > 1000 for f in out["figures"])
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_human_output(tmp_path, capsys):
    assert main(["navigate", "--scenario", str(SHORT), "--out", str(tmp_path)]) == 0
    assert "no collision" in capsys.readouterr().out


def test_bad_inputs_print_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SHORT.read_text().replace("radius = 0.006", "radius = 0.02"))
    nan = tmp_path / "nan.toml"
    nan.write_text(SHORT.read_text().replace("start = [0.020, 0.035, 1.2]", "start = [nan, 0, 0]"))
    broken = tmp_path / "broken.toml"
    broken.write_text("[robot\n")
    for path, needle in ((tmp_path / "missing.toml", "cannot read"), (bad, "obstacles[0]"),
                         (nan, "robot.start"), (broken, "not valid TOML")):
        rc = main(["navigate", "--scenario", str(path), "--out", str(tmp_path)])
        err = capsys.readouterr().err
        assert rc == 2
        assert err.startswith("stickslip navigate: error:") and needle in err
        assert err.count("\n") == 1 and "Traceback" not in err


def test_unknown_model_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["navigate", "--model", "quantum", "--scenario", str(SHORT)])
    assert "invalid choice" in capsys.readouterr().err


def test_physics_model_writes_a_renderable_trajectory(tmp_path, capsys):
    import json

    from stickslip_mj.physics.trajectory import Trajectory

    scenario = SHORT.parent / "physics_short.toml"
    rc = main(["navigate", "--model", "physics", "--controller", "favoured", "--scenario",
               str(scenario), "--t-end", "0.05", "--out", str(tmp_path), "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("final_distance_m", "min_clearance_m", "time_to_100um_s", "collided"):
        assert key in s
    tr = Trajectory.load(s["trajectory"])
    assert tr.meta["world"]["obstacles"] and tr.meta["controller"] == "favoured"
