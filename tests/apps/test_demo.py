"""The demo's lanes: the video rendered in parts and joined, and the parallel demo's bits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stickslip_mj.apps import demo as D
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.render import video as V


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A saved 0.02 s open-loop run (a trajectory the renderer can replay)."""
    traj = run_open_loop(build_model("as-built"), {Axis.X: AxisCommand.stepping(1200, 150, +1)},
                         0.02, record_every=50)[0]
    return traj.save(tmp_path_factory.mktemp("run") / "run.npz")


def test_video_parts_join_into_the_whole_video(egl, run_file, tmp_path):
    if not V.ffmpeg_available():
        pytest.skip("no ffmpeg: the demo renders its video in one part")
    import imageio_ffmpeg

    # 1.5 s at 4 fps: 6 frames, 3 in each part.
    parts = [D.video_part(run_file, tmp_path / f".part{k}.mp4", k, 2, fps=4.0, seconds=1.5)
             for k in range(2)]
    assert [p["frames"] for p in parts] == [3, 3]
    whole = V.join_videos([tmp_path / f".part{k}.mp4" for k in range(2)], tmp_path / "v.mp4")
    assert imageio_ffmpeg.count_frames_and_secs(str(whole))[0] == 6
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]  # the parts and the list are gone


def _numbers(summary: dict, folder) -> dict:
    """The summary without what differs between runs of the same bits (times, where, how)."""
    drop = {"wall_s", "timings", "workers", "render", "summary"}
    text = json.dumps({k: v for k, v in summary.items() if k not in drop})
    return json.loads(text.replace(str(folder), "DIR"))


@pytest.mark.slow  # two demos of 0.02 s (axes, kinematic runs, figures, a 200-frame video)
def test_parallel_demo_is_the_same_bits_as_in_sequence(egl, tmp_path):
    from stickslip_mj.cli.demo import SCENARIO
    from stickslip_mj.closed_loop.scenario import load_scenario

    scenario = load_scenario(SCENARIO)
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    seq = D.run_demo(one, scenario, preset="as-built", t_end=0.02, video=False, quiet=True,
                     workers=1)
    par = D.run_demo(two, scenario, preset="as-built", t_end=0.02, video=True, quiet=True,
                     workers=2)
    assert _numbers(seq, one) == _numbers(par, two)
    for name in ("physics_favoured", "physics_whole-space", "physics_favoured_control",
                 "physics_whole-space_control"):
        a, b = np.load(one / f"{name}.npz"), np.load(two / f"{name}.npz")
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name}: {key}")
    assert par["render"]["video_frames"] == 200 and (two / "physics_favoured.mp4").exists()
    assert not [p for p in two.iterdir() if p.name.startswith(".")]  # no part left behind
