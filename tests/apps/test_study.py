"""The robustness study: build seeds, its summary, table, figure and resume rows, and one robot
end to end on the CLI (a 2-point calibration and one control period of Section IV)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from matplotlib.collections import PathCollection

from stickslip_mj import cli
from stickslip_mj.apps.study import RobotRow, StudyResult, study_settings, study_tasks
from stickslip_mj.core.resume import ResumeStore
from stickslip_mj.figures.study import plot_study
from stickslip_mj.physics.params import get_preset, robot_preset


def _row(seed: int, t100: tuple[float, float], collided=(False, False), exists=True):
    return RobotRow(seed=seed, laws=("favoured", "whole-space"),
                    u_limits=np.array([0.02, 0.02, 3.0]),
                    u_max=np.array([0.01 + seed * 1e-3, 0.02, 1.0]) * exists,
                    c_sum=np.array([0.5, 0.6, 0.7]) if exists else np.full(3, np.nan),
                    exists=np.full(3, exists), u_max_used=np.array([0.01, 0.02, 1.0]),
                    u_max_source="calibration", time_to_100um=np.array(t100, float),
                    final_distance=np.array([5e-8, 2e-4 if np.isnan(t100[1]) else 1e-8]),
                    min_clearance=np.array([1e-3, 2e-3]), collided=np.array(collided))


@pytest.fixture(scope="module")
def result():
    settings = study_settings("paper_sim", t_end=1.0)
    rows = (_row(0, (9.0, 3.0)), _row(1, (8.0, np.nan)), _row(2, (7.0, 2.0), (True, False)),
            _row(3, (np.nan, 4.0), exists=False))
    return StudyResult(settings, rows)


def test_seed_3_is_the_shipped_as_built_robot():
    assert robot_preset(3) == get_preset("as-built")
    assert robot_preset(0) != robot_preset(1) and robot_preset(0) == robot_preset(0)


def test_summary_counts_success_and_spreads(result):
    s = result.summary()
    fav, whole = s["laws"]["favoured"], s["laws"]["whole-space"]
    # favoured: seeds 0 and 1 succeed; 2 collided; 3 never came within 100 um
    assert fav["successes"] == 2 and fav["success_rate"] == 0.5 and fav["collisions"] == 1
    assert fav["time_to_100um_s"] == dict(median=8.0, min=7.0, max=9.0, n=3)
    assert whole["successes"] == 3 and whole["time_to_100um_s"]["median"] == 3.0
    assert s["axes"]["x"]["exists"] == 3 and s["axes"]["x"]["c_sum"]["n"] == 3
    assert s["axes"]["x"]["u_max"]["max"] == pytest.approx(0.012)
    text = json.dumps(result.as_dict(), allow_nan=False)  # NaN became null
    assert json.loads(text)["rows"][3]["c_sum"] == [None, None, None]
    assert len(result.table()) == 8 and result.table()[1]["law"] == "whole-space"


def test_figure_draws_one_dot_per_robot(result):
    art = plot_study(result)
    assert len(art["axes"]) == 4
    assert [len(p.get_offsets()) for p in art["time"]] == [3, 3]
    assert [len(p.get_offsets()) for p in art["failed"]] == [1, 1]
    assert all(isinstance(p, PathCollection) and len(p.get_offsets()) == 4
               for p in art["distance"] + art["u_max"] + art["c_sum"])
    labels = [t.get_text() for t in art["axes"][0].get_legend().get_texts()]
    assert labels[0].startswith("favoured: 2/4 succeed (50%)")


def test_rows_survive_the_resume_folder(result, tmp_path):
    # the synthetic rows reach the goal after up to 9 s: a study of 10 s episodes
    task = study_tasks([3], dataclasses.replace(result.settings, t_end=10.0))[0]
    store = ResumeStore(tmp_path / "r", len, [task], RobotRow)
    # row 3 never reached the goal with the favoured law: its final distance is beyond 100 um
    row = dataclasses.replace(result.rows[3], final_distance=np.array([2e-4, 1e-8]))
    store.save(0, row)
    back = store.load(0)
    for name in ("u_max", "c_sum", "exists", "time_to_100um", "collided"):
        np.testing.assert_array_equal(getattr(back, name), getattr(row, name))
    assert back.laws == ("favoured", "whole-space") and back.collided.dtype == bool


@pytest.mark.slow
def test_one_robot_end_to_end(tmp_path, capsys):
    out = tmp_path / "study"
    code = cli.main(["study", "--robots", "1", "--grid", "2", "--axis-points", "2",
                     "--t-end", "0.01", "--out", str(out), "--json"])
    assert code == 0, capsys.readouterr().err
    data = json.loads(capsys.readouterr().out)
    (row,) = data["rows"]
    assert row["seed"] == 0 and set(row["laws"]) == {"favoured", "whole-space"}
    assert all(v > 0 for v in row["u_limits"])
    # one control period moves the robot a few micrometres of its 40 mm to the goal
    for law in row["laws"].values():
        assert law["time_to_100um_s"] is None and 0.035 < law["final_distance_m"] < 0.045
    assert data["summary"]["robots"] == 1
    assert sorted(p.name for p in out.iterdir()) == ["study.csv", "study.json", "study.png"]
