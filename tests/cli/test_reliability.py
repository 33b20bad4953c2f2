"""Issue 26's reproductions, each refused as the issue asks: one line, exit 2, nothing written.

Stored intermediate results (resume task files, team member files), maps that load but are
wrong, long and special paths, Ctrl-C at start-up, the environment's keywords and actions,
options that do not apply, and the clearer messages. The resume folders are made here with the
task specs the commands make (no simulation runs), then edited as a user or a crash would.
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from stickslip_mj import cli
from stickslip_mj.apps.study import RobotRow, run_robot, study_settings, study_tasks
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import read_npz, shipped, write_npz
from stickslip_mj.core.resume import ResumeStore
from stickslip_mj.maps import tasks
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.measure import Measured
from stickslip_mj.maps.whole_space import WholeSpaceData
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import get_preset
from stickslip_mj.physics.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
STICKSLIP = Path(sys.executable).parent / "stickslip"
LONG = "a" * 300  # one path component over the 255 bytes of NAME_MAX


def refused(capsys, argv: list[str], *needles: str) -> str:
    """Run the CLI: exit 2, one line on stderr holding every needle, no traceback."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, (argv, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


def _edit(path: Path, **arrays) -> None:
    """Rewrite a data file with some arrays replaced (bypassing the schema, as an editor)."""
    data = read_npz(path, what="x", format="stickslip_mj.sweep_task", version=2)
    write_npz(path, data.header["format"], data.header["version"], data.header,
              {**data.arrays, **arrays})


def _edit_fields(path: Path, **fields) -> None:
    data = read_npz(path, what="x", format="stickslip_mj.sweep_task", version=2)
    head = dict(data.header, fields=dict(data.header["fields"], **fields))
    write_npz(path, head["format"], head["version"], head, data.arrays)


# ------------------------------------------------------------------- 1: resumed study results

STUDY = ["study", "--robots", "1", "--grid", "2", "--axis-points", "2", "--t-end", "0.02",
         "--scenario", "physics_short"]


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory) -> Path:
    """A resume folder of STUDY with one finished (synthetic, consistent) robot row."""
    settings = study_settings("physics_short", t_end=0.02, grid=2, axis_points=2)
    specs = study_tasks([0], settings)
    folder = tmp_path_factory.mktemp("study") / "r"
    store = ResumeStore(folder, run_robot, specs, RobotRow,
                        settings=dict(settings.words(), seeds=[0]))
    store.save(0, RobotRow(
        seed=0, laws=settings.laws, u_limits=np.array([0.02, 0.02, 3.0]),
        u_max=np.array([0.01, 0.01, 1.0]), c_sum=np.array([0.5, 0.5, 0.5]),
        exists=np.ones(3, bool), u_max_used=np.array([0.01, 0.01, 1.0]),
        u_max_source="calibration", time_to_100um=np.full(2, np.nan),
        final_distance=np.array([0.012, 0.012]), min_clearance=np.array([1e-3, 1e-3]),
        collided=np.zeros(2, bool)))
    return folder


STUDY_EDITS = {
    "time out of range": (dict(time_to_100um=np.array([-5.0, 1e300])), "time_to_100um"),
    "time NaN but arrived": (dict(final_distance=np.array([1e-6, 0.012])), "final_distance"),
    "flags as numbers": (dict(collided=np.array([0.0, 1.0])), "collided"),
    "short array": (dict(u_limits=np.array([0.02, 0.02])), "u_limits"),
    "text array": (dict(u_max=np.array(["a", "b", "c"])), "u_max"),
    "float32": (dict(c_sum=np.array([0.5, 0.5, 0.5], np.float32)), "c_sum"),
    "c beyond (4)": (dict(c_sum=np.array([0.5, 2.0, 0.5])), "c_sum"),
    "exists but no u_max": (dict(u_max=np.array([0.0, 0.01, 1.0])), "u_max"),
}


@pytest.mark.parametrize("edit", STUDY_EDITS, ids=list(STUDY_EDITS))
def test_an_edited_study_task_file_is_refused_by_name(study_folder, tmp_path, capsys, edit):
    folder = tmp_path / "r"
    shutil.copytree(study_folder, folder)
    arrays, needle = STUDY_EDITS[edit]
    _edit(folder / "task-00000.npz", **arrays)
    out = tmp_path / "s2"
    refused(capsys, [*STUDY, "--resume", str(folder), "--out", str(out), "--json"],
            "task-00000.npz", needle, "remove it")
    assert not out.exists()


@pytest.mark.parametrize("fields,needle", [(dict(seed=5), "seed"),
                                           (dict(laws=["whole-space", "favoured"]), "laws")])
def test_a_study_task_file_of_another_robot_or_laws_is_refused(study_folder, tmp_path, capsys,
                                                               fields, needle):
    folder = tmp_path / "r"
    shutil.copytree(study_folder, folder)
    _edit_fields(folder / "task-00000.npz", **fields)
    refused(capsys, [*STUDY, "--resume", str(folder), "--out", str(tmp_path / "o")], needle)


def test_the_unedited_study_folder_is_believed(study_folder, tmp_path, capsys):
    folder = tmp_path / "r"
    shutil.copytree(study_folder, folder)
    assert cli.main([*STUDY, "--resume", str(folder), "--out", str(tmp_path / "o"),
                     "--json"]) == 0, capsys.readouterr().err


# ----------------------------------------------------------------------- 2: calibrate resume

def _fake_measure(built, commands, *, timing, nthread, progress):
    """Consistent stand-in measurements (velocity along the stepping axis = 20 um x f)."""
    n = len(commands)
    vel = np.zeros((n, 3))
    step = np.full(n, np.nan)
    for i, cmds in enumerate(commands):
        for axis, c in cmds.items():
            j = [Axis.X, Axis.Y, Axis.THETA].index(axis)
            if c.frequency > 0:
                vel[i, j] = c.direction * 20e-6 * c.frequency
                step[i] = vel[i, j] / c.frequency
    return Measured(vel, vel.copy(), step, np.zeros(n), np.zeros((n, 3)))


@pytest.fixture(scope="module")
def calibrate_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("cal") / "rc"
    mp = pytest.MonkeyPatch()
    mp.setattr(tasks, "measure", _fake_measure)
    try:
        cli.main(["calibrate", "--grid", "2", "--nthread", "1", "--resume", str(folder),
                  "--out", str(folder.parent / "m.npz")])
    finally:
        mp.undo()
    assert len(list(folder.glob("task-*.npz"))) == 5
    return folder


CAL_EDITS = {
    "truncated": (lambda p: _edit(p, velocity=np.zeros((2, 3))), "velocity"),
    "strings": (lambda p: _edit(p, velocity=np.full((4, 3), "x")), "velocity"),
    "NaN": (lambda p: _edit(p, repeat=np.full((4, 3), np.nan)), "repeat"),
    "rescaled step": (lambda p: _edit(
        p, step_per_cycle=1.5 * read_npz(p, what="x", format="stickslip_mj.sweep_task",
                                         version=2).arrays["step_per_cycle"]), "step_per_cycle"),
    "a folder": (lambda p: (p.unlink(), p.mkdir()), "not a file"),
}


@pytest.mark.parametrize("edit", CAL_EDITS, ids=list(CAL_EDITS))
def test_an_edited_calibrate_task_file_is_refused_not_crashed(calibrate_folder, tmp_path,
                                                              monkeypatch, capsys, edit):
    folder = tmp_path / "rc"
    shutil.copytree(calibrate_folder, folder)
    how, needle = CAL_EDITS[edit]
    how(folder / "task-00000.npz")
    monkeypatch.setattr(tasks, "measure", _fake_measure)
    out = tmp_path / "m.npz"
    refused(capsys, ["calibrate", "--grid", "2", "--nthread", "1", "--resume", str(folder),
                     "--out", str(out)], "task-00000.npz", needle)
    assert not out.exists()


# ---------------------------------------------------------------------------- 3: team renders

def _member(robot: int | None, robots: int | None, run: str, folder: Path, name: str,
            controller: str = "favoured", raw: bool = False) -> Path:
    """A three-sample trajectory of a team member (meta robot k of n, run identity)."""
    n, dt, every = 3, 2e-6, 5
    t = np.arange(n) * dt * every
    meta = dict(preset="as-built", model_hash="0" * 64, timestep=dt, record_every=every,
                kind="closed-loop", controller=controller, scenario="swap3", run=run)
    if robot is not None:
        meta.update(robot=robot, robots=robots)
    arrays = dict(t=t, pose=np.zeros((n, 3)), height=np.full(n, 0.0155),
                  leg_deflection=np.zeros((n, 6)), voltage=np.zeros((n, 6)),
                  quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
    path = folder / name
    if raw:
        write_npz(path, "stickslip_mj.trajectory", 1, dict(meta=meta), arrays)
        return path
    return Trajectory(**arrays, meta=meta).save(path)


def test_render_refuses_robot_files_of_two_runs(tmp_path, capsys):
    a = _member(0, 2, "a" * 32, tmp_path, "a_robot0.npz")
    b = _member(1, 2, "b" * 32, tmp_path, "b_robot1.npz", controller="whole-space")
    refused(capsys, ["render", str(a), str(b), "--out", str(tmp_path / "o")], "another run")
    assert not (tmp_path / "o").exists()


def test_render_refuses_robot_5_of_3_and_a_lone_team_member(tmp_path, capsys):
    five = _member(5, 3, "a" * 32, tmp_path, "five.npz", raw=True)
    refused(capsys, ["render", str(five), "--out", str(tmp_path / "o")], "meta.robot = 5")
    one = _member(1, 3, "a" * 32, tmp_path, "one.npz")
    refused(capsys, ["render", str(one), "--out", str(tmp_path / "o")], "every robot's file")


# ------------------------------------------------------------- 4 and 6: long and special paths

@pytest.mark.parametrize("argv", [
    ["navigate", "--model", "kinematic", "--scenario", LONG],
    ["navigate", "--model", "kinematic", "--scenario", "short", "--out", f"x/{LONG}"],
    ["study", "--scenario", f"{LONG}.toml"],
    ["calibrate", "--resume", LONG],
    ["errormap", "--plane", "xy", "--grid", "3", "--map", f"{LONG}.npz"],
    ["render", f"{LONG}.npz"],
    ["drive", "--axis", "x", "--direction", "+", "--frequency", "500", "--amplitude", "100",
     "--duration", "0.01", "--out", f"{LONG}.npz"],
    ["demo", "--out", LONG],
], ids=["scenario", "out", "study-scenario", "resume", "map", "render-input", "drive-out",
        "demo-out"])
def test_a_path_component_over_255_bytes_is_refused_before_any_work(tmp_path, monkeypatch,
                                                                     capsys, argv):
    monkeypatch.chdir(tmp_path)
    refused(capsys, argv, "255 bytes")
    assert list(tmp_path.iterdir()) == []


def test_a_fifo_as_scenario_is_refused_not_read(tmp_path, capsys):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)  # reading it would block until a writer came
    refused(capsys, ["navigate", "--model", "kinematic", "--scenario", str(fifo), "--out",
                     str(tmp_path / "o")], "FIFO")


def test_an_absurd_video_is_refused_with_its_cost(tmp_path, capsys):
    run = _member(None, None, "a" * 32, tmp_path, "run.npz")
    err = refused(capsys, ["render", str(run), "--fps", "240", "--video-seconds", "3600",
                           "--out", str(tmp_path / "o")], "864000 frames", "--allow-long")
    assert "h" in err and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------- 5: Ctrl-C at start-up

@pytest.mark.parametrize("delay", [0.3, 0.8])
def test_ctrl_c_while_the_modules_load_exits_130_without_a_traceback(tmp_path, delay):
    proc = subprocess.Popen(
        [str(STICKSLIP), "navigate", "--model", "kinematic", "--scenario", "short", "--out",
         str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, MPLBACKEND="Agg"),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        proc.wait(delay)
    except subprocess.TimeoutExpired:
        pass
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    # The imports take over a second: a signal this early always lands in them. (One in the
    # interpreter's own start-up, before site.py has run, some 50 ms, is Python's to report.)
    assert proc.returncode == 130 and err.strip().endswith("interrupted"), err


def test_an_interrupt_inside_an_extensions_initialisation_is_an_interrupt(monkeypatch, capsys):
    # Under load a SIGINT can land inside mujoco's C initialisation, which turns it into
    # "ImportError: initialization failed" raised from the KeyboardInterrupt (seen in CI).
    import builtins

    from stickslip_mj import cli

    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "mujoco":
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise ImportError("initialization failed") from exc
        return real(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "mujoco")
    monkeypatch.setattr(builtins, "__import__", fake)
    assert cli.main(["navigate", "--help"]) == 130
    assert capsys.readouterr().err.strip() == "stickslip: interrupted"


# ------------------------------------------------------------------------ 7: the environment

def test_a_scan_rate_of_1e_308_does_not_overflow():
    robot, amp = get_preset("nominal").robot, get_preset("nominal").amplifier
    for rate in (1e-308, 5e-324, -1e-308):  # the re-centring scan the inverse map sends
        v = Drive(robot, amp).generate({Axis.X: AxisCommand.scanning(rate, recenter=True)},
                                       100, 2e-6)
        assert np.isfinite(v).all() and np.abs(v).max() < 1e-300


gymnasium = pytest.importorskip("gymnasium")


@pytest.mark.parametrize("kw,needle", [
    (dict(width=0), "width"), (dict(height=10**6), "height"), (dict(width=2.5), "width"),
    (dict(nthread=-1), "nthread"), (dict(nthread=True), "nthread"),
    (dict(t_end=True), "t_end"), (dict(velocity="no"), "velocity"),
    (dict(collision_penalty="1"), "collision_penalty"), (dict(preset=3), "preset"),
    (dict(scenario=3), "scenario"),
])
def test_environment_keywords_are_checked_at_construction(kw, needle):
    from stickslip_mj.apps import env as E

    with pytest.raises(UserError) as exc:
        E.NavigateEnv(**{"scenario": "physics_short", **kw})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


# ------------------------------------------------------------ 8: maps that load but are wrong

def _rewrite(src: Path, dst: Path, **arrays) -> Path:
    with np.load(src, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    entries.update(arrays)
    with open(dst, "wb") as f:
        np.savez_compressed(f, **entries)
    return dst


@pytest.fixture(scope="module")
def as_built():
    return build_model("as-built")


def test_a_whole_space_map_with_a_zero_scale_or_swapped_columns_is_refused(tmp_path, as_built):
    src = shipped("whole", "as-built")
    with np.load(src) as z:
        scale, req, perf, d = z["u_scale"], z["requested"], z["performed"], z["direction"]
    cases = {"zero scale": (dict(u_scale=np.array([0.0, scale[1], scale[2]])), "u_scale"),
             "swapped": (dict(requested=perf, performed=req), "requested"),
             "rescaled": (dict(requested=1.5 * req, u_scale=scale), "requested"),
             "int32 directions": (dict(direction=d.astype(np.int32)), "direction")}
    for name, (arrays, needle) in cases.items():
        bad = _rewrite(src, tmp_path / f"{name}.npz", **arrays)
        with pytest.raises(UserError, match=needle):
            WholeSpaceData.load(bad)


def test_an_inverse_map_of_another_dtype_or_scaled_frequencies_is_refused(tmp_path, as_built):
    src = shipped("map", "as-built")
    with np.load(src) as z:
        f = z["frequency"]
    for name, freq, needle in (("int64", f.astype(np.int64), "dtype int64"),
                               ("float32", f.astype(np.float32), "dtype float32"),
                               ("scaled", 1.5 * f, "frequency")):
        bad = _rewrite(src, tmp_path / f"{name}.npz", frequency=freq)
        with pytest.raises(UserError, match=needle):
            InverseMap.load(bad, as_built)


def test_a_duplicated_zip_entry_is_refused(tmp_path):
    bad = tmp_path / "dup.npz"
    shutil.copy(shipped("map", "as-built"), bad)
    second = io.BytesIO()  # a valid entry of other values, which numpy would read instead
    with np.load(bad) as z:
        np.save(second, 2 * z["frequency"])
    with zipfile.ZipFile(bad, "a") as z, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile's "Duplicate name"
        z.writestr("frequency.npy", second.getvalue())
    with pytest.raises(UserError, match="more than once"):
        read_npz(bad, what="inverse map", format="stickslip_mj.inverse_map", version=1)


def test_the_hint_for_a_foreign_shipped_map_never_overwrites_the_package(as_built):
    nominal = build_model("nominal")
    with pytest.raises(UserError) as exc:
        InverseMap.load(shipped("map", "as-built"), nominal)
    text = str(exc.value)
    assert "reinstall" in text and f"--out {shipped('map', 'as-built')}" not in text


# ---------------------------------------------------------- 9: options that do not apply

def test_options_that_do_not_apply_are_refused(tmp_path, capsys):
    refused(capsys, ["calibrate", "--space", "whole", "--grid", "1000000", "--out",
                     str(tmp_path / "w.npz")], "--grid", "--space whole")
    refused(capsys, ["calibrate", "--space", "axes", "--drive", "superpose", "--out",
                     str(tmp_path / "m.npz")], "--drive", "--space axes")
    text = (ROOT / "scenarios" / "physics_short.toml").read_text()
    assert "[physics]" not in text
    scen = tmp_path / "nominal.toml"
    scen.write_text(text + '\n[physics]\npreset = "nominal"\n')
    # the smallest study, should the refusal ever be lost
    refused(capsys, [*STUDY[:-2], "--scenario", str(scen), "--out", str(tmp_path / "o")],
            "preset = 'nominal'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nominal.toml"]


# ------------------------------------------------------------------- 10: clearer messages

def test_clearer_messages(tmp_path, capsys):
    short = (ROOT / "scenarios" / "short.toml").read_text()
    empty = tmp_path / "empty.toml"
    empty.write_text("robots = []\n" + short.split("[robot]")[0])
    refused(capsys, ["study", "--scenario", str(empty), "--out", str(tmp_path / "o")],
            "robots = []")
    refused(capsys, ["navigate", "--model", "kinematic", "--scenario", ""],
            "give a file or folder name")
    refused(capsys, ["errormap", "--plane", "xy", "--grid", "3", "--map", str(tmp_path)],
            "is a folder")
    log = tmp_path / "k.npz"
    write_npz(log, "stickslip_mj.kinematic_run", 1, {}, dict(t=np.zeros(2)))
    refused(capsys, ["render", str(log), "--out", str(tmp_path / "o")], "kinematic run")


def test_a_byte_order_mark_is_read_past(tmp_path, capsys):
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + (ROOT / "scenarios" / "short.toml").read_bytes())
    from stickslip_mj.closed_loop.scenario import load_scenario

    plain, read = load_scenario(ROOT / "scenarios" / "short.toml"), load_scenario(bom)
    np.testing.assert_array_equal(read.start, plain.start)
    np.testing.assert_array_equal(read.goal, plain.goal)
    assert read.world.workspace == plain.world.workspace
