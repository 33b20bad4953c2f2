"""Offscreen rendering: frames, the camera projection against the rendered LEDs, trail, CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from stickslip_mj.apps.demo import DEMO_LOOK
from stickslip_mj.cli import main
from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.physics.trajectory import Trajectory, quat_from_yaw
from stickslip_mj.render import framing as F
from stickslip_mj.render import polyline as PL
from stickslip_mj.render import renderer as R
from stickslip_mj.render import replay as RP
from stickslip_mj.render import video as V

W, H = 640, 480


@pytest.fixture(scope="module")
def built():
    return build_model("as-built")


@pytest.fixture(scope="module")
def sim_traj(built) -> Trajectory:
    """0.05 s of stepping along body x from an off-centre, turned start (~1 mm of travel)."""
    return run_open_loop(built, {Axis.X: AxisCommand.stepping(1200, 150, +1)}, 0.05,
                         start=(0.004, -0.003, 0.6), record_every=50)[0]


@pytest.fixture(scope="module")
def arc_traj(sim_traj) -> Trajectory:
    """A 40-sample quarter circle of radius 30 mm, turning, with a world; legs at rest."""
    n = 40
    s = np.linspace(0, np.pi / 2, n)
    pose = np.column_stack([0.03 * np.cos(s), 0.03 * np.sin(s), s + 0.3])
    world = {"workspace": {"center": [0.0, 0.0], "radius": 0.06},
             "obstacles": [{"center": [-0.02, -0.02], "radius": 0.008}], "robot_radius": 0.015}
    quat = np.array([quat_from_yaw(a) for a in pose[:, 2]])
    return Trajectory(t=np.linspace(0, 1, n), pose=pose, height=np.full(n, sim_traj.height[0]),
                      leg_deflection=np.tile(sim_traj.leg_deflection[0], (n, 1)),
                      voltage=np.zeros((n, 6)), quat=quat,
                      meta=dict(sim_traj.meta, world=world))


def red_blobs(img: np.ndarray) -> np.ndarray:
    """Centroids (column, row) of the emissive-red LED blobs, (k, 2), px."""
    im = img.astype(int)
    mask = (im[..., 0] > 170) & (im[..., 0] - np.maximum(im[..., 1], im[..., 2]) > 60)
    lab, k = ndimage.label(mask)
    rows_cols = ndimage.center_of_mass(mask, lab, range(1, k + 1))
    return np.array([(c, r) for r, c in rows_cols]).reshape(-1, 2)


def test_frames_are_not_blank(egl, built, sim_traj):
    frames = R.render_frames(sim_traj, times=[0.0, sim_traj.t[-1]], width=W, height=H,
                             built=built)
    assert frames.shape == (2, H, W, 3) and frames.dtype == np.uint8
    assert frames.reshape(2, -1).std(axis=1).min() > 10  # plate, robot and LEDs, not flat
    oblique = R.render_frames(sim_traj, camera="oblique", times=[0.0], width=W, height=H,
                              built=built)
    assert oblique.std() > 10 and np.abs(oblique[0].astype(int) - frames[0]).mean() > 5


@pytest.mark.parametrize("which", ["sim", "arc"])
def test_leds_where_projection_says(egl, built, sim_traj, arc_traj, which):
    traj = sim_traj if which == "sim" else arc_traj
    with R.Renderer(traj, width=W, height=H, built=built) as r:
        for i in (0, len(traj) // 2, len(traj) - 1):
            img = r.render(i, trail=False)
            predicted = r.projection.project(RP.led_positions(built, traj, i))
            blobs = red_blobs(img)
            assert len(blobs) == 4, f"sample {i}: found {len(blobs)} red blobs"
            # Each LED is a ~0.6 mm disc (7-9 px here); its blob centroid is the projection of
            # its top centre up to antialiasing and the 0.5 mm between the site and the lens top
            # seen slightly off-axis, well under a pixel: 1.5 px allows for both.
            d = np.linalg.norm(predicted[:, None] - blobs[None], axis=-1)
            assert d.min(axis=1).max() < 1.5, d.min(axis=1)


@pytest.mark.parametrize("look", [R.Look(), DEMO_LOOK], ids=["render", "demo"])
def test_trail_follows_path(egl, built, arc_traj, look):
    # The demo's chords lie within 0.25 px of the path, its capsules are coarser (12 x 4): the
    # same bounds hold, whose margins are a pixel or more.
    traj = dataclasses.replace(arc_traj, meta={k: v for k, v in arc_traj.meta.items()
                                               if k != "world"})
    with R.Renderer(traj, width=W, height=H, built=built, look=look) as r:
        img = r.render(len(traj) - 1).astype(int)
        bare = r.render(len(traj) - 1, trail=False).astype(int)
        proj = r.projection
        z = r.line_width
    trail = np.argwhere(np.abs(img - bare).sum(axis=-1) > 60)[:, ::-1]  # (column, row)
    dense = np.linspace(0, 1, 2000)
    s = dense * np.pi / 2
    path_px = proj.project(np.column_stack([0.03 * np.cos(s), 0.03 * np.sin(s),
                                            np.full_like(s, z)]))
    assert len(trail) > 200
    # Every changed pixel lies on the trail: within the capsule's radius (1.5 px) plus 1.5 px.
    d = np.linalg.norm(trail[:, None] - path_px[None], axis=-1).min(axis=1)
    assert np.percentile(d, 99) < 3.0
    # Every path point outside the robot's disc at the end has trail pixels next to it.
    end = traj.pose[-1, :2]
    visible = np.hypot(0.03 * np.cos(s) - end[0], 0.03 * np.sin(s) - end[1]) > 0.016
    d2 = np.linalg.norm(path_px[visible][:, None] - trail[None], axis=-1).min(axis=1)
    assert d2.max() < 2.0


def test_scale_bar_length_in_pixels(egl, built, sim_traj):
    with R.Renderer(sim_traj, width=W, height=H, built=built) as r:
        img = r.render(0, trail=False).astype(int)
        view, bar, length, z, radius = r.view, r.bar, r.bar_length, r.line_width, 1.3 * r.line_width
    # Pinhole camera straight down at height h = distance - z above the bar: f = (H/2)/tan(fovy/2)
    # px, so a length L spans f*L/h px, and the capsule's caps add 2*radius.
    f = (H / 2) / np.tan(np.radians(view.fovy) / 2)
    h = view.distance - z
    expected = f * (length + 2 * radius) / h
    dark = np.all(img < 40, axis=-1)
    row = int(round(r.projection.project(bar[0])[1]))
    cols = np.flatnonzero(dark[row])
    assert abs((cols.max() - cols.min() + 1) - expected) < 2.0


@pytest.mark.parametrize("look", [R.Look(), DEMO_LOOK], ids=["render", "demo"])
def test_world_is_drawn(egl, built, arc_traj, look):
    bare = dataclasses.replace(arc_traj, meta={k: v for k, v in arc_traj.meta.items()
                                               if k != "world"})
    view = F.frame_camera(arc_traj, world=F.World.from_meta(arc_traj.meta), width=W, height=H)
    with_world = R.render_frames(arc_traj, times=[0.0], view=view, built=built, trail=False,
                                 look=look)[0]
    without = R.render_frames(bare, times=[0.0], view=view, built=built, trail=False,
                              look=look)[0]
    proj = F.camera_projection(built.model, view, width=W, height=H)
    c, rr = np.round(proj.project([-0.02, -0.02, 0.001])).astype(int)
    assert np.abs(with_world[rr, c].astype(int) - without[rr, c]).sum() > 30  # the obstacle
    c, rr = np.round(proj.project([0.0, -0.06, 0.0])).astype(int)  # on the boundary ring
    assert with_world[rr - 1:rr + 2, c].max(axis=-1).min() < 60


def test_video_times_rule(sim_traj):
    times, speed = V.video_times(sim_traj, 30)
    assert len(times) == 300 and times[0] == sim_traj.t[0] and times[-1] == sim_traj.t[-1]
    assert speed == pytest.approx(sim_traj.duration / 10)
    long = dataclasses.replace(sim_traj, t=sim_traj.t * 600)  # 30 s: real time
    assert V.video_times(long, 10)[1] == pytest.approx(1.0)


@pytest.mark.parametrize("ffmpeg", [True, False])
def test_write_video(tmp_path, monkeypatch, ffmpeg):
    import imageio.v2 as iio

    if not ffmpeg:
        monkeypatch.setattr(V, "ffmpeg_available", lambda: False)
    frames = (np.full((31, 41, 3), 20 * k, np.uint8) for k in range(6))
    path = V.write_video(frames, tmp_path / "v.mp4", fps=5, progress=False)
    assert path.suffix == (".mp4" if ffmpeg else ".gif") and path.stat().st_size > 0
    if ffmpeg:
        import imageio_ffmpeg

        assert imageio_ffmpeg.count_frames_and_secs(str(path))[0] == 6
    else:
        assert len(iio.mimread(path)) == 6
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


def test_cli_writes_sheet_and_video(egl, tmp_path, sim_traj, capsys):
    run = tmp_path / "run.npz"
    dataclasses.replace(sim_traj, meta=dict(sim_traj.meta, model_hash="0" * 64)).save(run)
    rc = main(["render", str(run), "--out", str(tmp_path / "o"), "--width", "160",
               "--height", "120", "--fps", "5", "--video-seconds", "1"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "note:" in out and "model hash" in out
    assert (tmp_path / "o" / "run_snapshots.png").stat().st_size > 0
    assert (tmp_path / "o" / "run.mp4").stat().st_size > 0


@pytest.mark.parametrize("args", [
    ["--width", "0"], ["--width", "nan"], ["--height", "-3"], ["--height", "99999"],
    ["--width", "12.5"], ["--fps", "0"], ["--camera", "side"],
])
def test_cli_bad_arguments(tmp_path, sim_traj, capsys, args):
    run = tmp_path / "run.npz"
    sim_traj.save(run)
    assert main(["render", str(run), "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


def test_cli_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    for path in (tmp_path / "missing.npz", bad):
        assert main(["render", str(path), "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path.name) in err


def test_cli_without_egl(egl, tmp_path, sim_traj, capsys, monkeypatch):
    from mujoco import egl as mj_egl

    def no_context(*_):
        raise RuntimeError("Cannot create an EGL context.")

    monkeypatch.setattr(mj_egl, "GLContext", no_context)
    run = tmp_path / "run.npz"
    sim_traj.save(run)
    assert main(["render", str(run), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "EGL is unavailable" in err and "apt-get install libegl1" in err


def _drawn_distance(px: np.ndarray, idx: np.ndarray, upto: int) -> np.ndarray:
    """Distance of each sample up to ``upto`` from the trail drawn there (kept, then upto), px."""
    pts = np.vstack([px[idx[idx <= upto]], px[upto]])
    a, b = pts[:-1], pts[1:]
    q = px[:upto + 1, None]
    ab = b - a
    s = np.clip(np.sum((q - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    return np.linalg.norm(q - a - s[..., None] * ab, axis=-1).min(axis=1)


def test_chord_trail_stays_within_its_tolerance_at_every_frame():
    # A path of arcs and straight runs (px), with a sub-pixel jitter and a long rest in place,
    # like a robot's that settles: seeded, so the same path every run.
    rng = np.random.default_rng(7)
    s = np.linspace(0, 3 * np.pi, 3000)
    path = np.column_stack([100 + 60 * np.cos(s) + 8 * s, 100 + 40 * np.sin(2 * s)])
    path = np.vstack([path, np.repeat(path[-1:], 2000, axis=0)])
    px = path + rng.uniform(-0.05, 0.05, path.shape)
    tol = 0.25
    idx = PL.chord_indices(px, tolerance=tol)
    assert idx[0] == 0 and np.all(np.diff(idx) > 0)
    # Each sample lies within tol of a candidate before it (a sample is a candidate once tol
    # from the last one), each candidate within tol of its chord, and the last chord moves by
    # at most tol where the frame's own sample replaces the last candidate: 3 tol in all.
    for upto in (1, 500, 1234, 2999, 3500, len(px) - 1):
        assert _drawn_distance(px, idx, upto).max() <= 3 * tol, upto
    # The arc-length sampling keeps a sample every 0.9 px of a path whose jitter adds length.
    assert len(idx) < len(PL.arc_indices(px, step=0.9)) / 3
    assert len(PL.chord_indices(np.repeat(px[:1], 50, axis=0), tolerance=tol)) == 1


def test_ring_chords_keep_the_sagitta_within_the_tolerance():
    for radius in (3.0, 52.0, 222.0, 2000.0):
        for tol in (0.1, 0.25, 1.0):
            n = PL.ring_chords(radius, tolerance=tol, most=10_000)
            assert radius * (1 - np.cos(np.pi / n)) <= tol  # sagitta of a chord of 2 pi / n
            assert n == 8 or radius * (1 - np.cos(np.pi / (n - 1))) > tol  # and the fewest
    assert PL.ring_chords(222.0, tolerance=0.01, most=160) == 160


@pytest.mark.parametrize("kw", [dict(tolerance=float("nan")), dict(tolerance=-0.1),
                                dict(tolerance=11.0), dict(detail=(2, 4)), dict(detail=(12,)),
                                dict(shadow_size=10)])
def test_look_refuses_bad_values(kw):
    with pytest.raises(UserError, match="look"):
        R.Look(**kw)


def test_a_look_leaves_the_model_as_it_was(egl, built, sim_traj):
    q = built.model.vis.quality
    quality = (q.numslices, q.numstacks, q.shadowsize)
    with R.Renderer(sim_traj, width=64, height=48, built=built, look=DEMO_LOOK) as r:
        assert not r.scene.flags[R.mujoco.mjtRndFlag.mjRND_REFLECTION]
    assert (q.numslices, q.numstacks, q.shadowsize) == quality
    with R.Renderer(sim_traj, width=64, height=48, built=built) as r:
        assert r.scene.flags[R.mujoco.mjtRndFlag.mjRND_REFLECTION]
        assert np.array_equal(r._trail_idx[0], PL.arc_indices(sim_traj.pose[:, :2],
                                                              step=0.6 * r.line_width))
