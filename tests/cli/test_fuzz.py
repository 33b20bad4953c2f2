"""Fuzz the command line: random argument vectors and scenario files built from edge values.

Every command is called in-process (``stickslip_mj.cli.main``) with arguments drawn from edge
sets (NaN, infinities, -0, 1e-300, 1e300, huge integers, empty strings, paths onto existing files
and folders, unwritable places) mixed with valid values. The properties, for every vector:

* the exit status is 0 or 2 (argparse's usage errors are 2 too);
* no traceback, and a refusal is one line on stderr;
* on exit 2 nothing is written (the folder listing, hidden files included, is unchanged);
* on exit 0 every JSON number is finite, no hidden temporary file is left, and ``--out`` was
  not a path that must be refused (onto a folder or a file of the wrong kind, unwritable).

The valid members of each edge set are small (durations of a few milliseconds, 16-64 px
images), so that a vector that happens to be valid runs in well under a second. The three
long jobs (``calibrate``, ``errormap``, ``demo``) never run: their library call is replaced by one
that raises :class:`WouldRun`; reaching it means every argument was accepted, and the test then
checks that nothing was written before that point (outputs are checked before simulating).

Examples are derandomized, so CI runs the same vectors every time.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from stickslip_mj import cli
from stickslip_mj.cli import calibrate as calibrate_cmd
from stickslip_mj.cli import demo as demo_cmd
from stickslip_mj.cli import errormap as errormap_cmd

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "scenarios" / "short.toml"


def fuzz(n: int):
    """Hypothesis settings of these tests: bounded, reproducible, no example database."""
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


# Numbers as the user types them. The valid members are small for every option they go to.
NUMBERS = ["nan", "NaN", "inf", "-inf", "-0", "0", "-1", "1e-300", "1e-320", "1e300", "1e308",
           "-1e300", "1" + "0" * 30, "", " ", "abc", "0x10", "1" + "0" * 5000]
INTEGERS = ["0", "-1", "1" + "0" * 30, "nan", "1.5", "", "1e3", "-0", "1" + "0" * 5000]
# Output paths, relative to the example's folder (the current directory while it runs).
OUTS = ["out", "out.npz", "adir", "adir.npz", "afile", "afile.npz", "afile/sub",
        "afile/sub.npz", "/proc/stickslip-fuzz", "/proc/stickslip-fuzz.npz", "", "new/deep/o",
        "new/deep/o.npz"]


# --out values every command must refuse: a folder where a file is written (drive, calibrate)
# or a file where a folder is, a place under a file, an unwritable place, nothing.
UNWRITABLE = {"afile/sub", "afile/sub.npz", "/proc/stickslip-fuzz", "/proc/stickslip-fuzz.npz", ""}
BAD_OUT = {"file": UNWRITABLE | {"adir.npz"} | {o for o in OUTS if not o.endswith(".npz")},
           "folder": UNWRITABLE | {"afile", "afile.npz"}}


def _accepted_out_is_sound(argv: list[str]) -> None:
    """An accepted vector (exit 0, or every check passed) has no --out it must refuse."""
    if "--out" not in argv:
        return
    out = argv[argv.index("--out") + 1]
    kind = "file" if argv[0] in ("drive", "calibrate") else "folder"
    assert out not in BAD_OUT[kind], (argv, f"--out {out!r} was accepted")


class WouldRun(Exception):
    """Raised in place of a long job's library call: every argument was accepted."""


def _would_run(*args, **kwargs):
    raise WouldRun()


@pytest.fixture(scope="module")
def run_npz(tmp_path_factory) -> Path:
    """A tiny recorded trajectory (2 ms of stepping) for ``render``."""
    from stickslip_mj.physics.drive import Axis, AxisCommand
    from stickslip_mj.physics.model import build_model
    from stickslip_mj.physics.sim import run_open_loop

    traj = run_open_loop(build_model("as-built"), {Axis.X: AxisCommand.stepping(1000, 150, 1)},
                         0.002, record_every=50)[0]
    return traj.save(tmp_path_factory.mktemp("traj") / "run.npz")


@pytest.fixture
def long_jobs_replaced(monkeypatch):
    monkeypatch.setattr(calibrate_cmd, "calibrate", _would_run)
    monkeypatch.setattr(errormap_cmd, "measure_errormap", _would_run)
    monkeypatch.setattr(demo_cmd, "run_demo", _would_run)


def _listing(folder: Path) -> dict[str, int]:
    """Every path under ``folder`` (hidden ones too) with its size (-1 for folders)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames:
            out[os.path.relpath(os.path.join(dirpath, name), folder)] = -1
        for name in filenames:
            p = os.path.join(dirpath, name)
            out[os.path.relpath(p, folder)] = os.lstat(p).st_size  # a link is not followed
    return out


def _no_constant(name: str):
    raise AssertionError(f"JSON holds {name}")


def _all_finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_all_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_all_finite(v) for v in value)
    return True


@contextlib.contextmanager
def _example_folder(base: Path, run_npz: Path | None = None):
    """A fresh folder with the files the paths point at; the current directory meanwhile."""
    root = Path(tempfile.mkdtemp(dir=base))
    (root / "afile").write_text("x")
    (root / "afile.npz").write_bytes(b"not a zip")
    (root / "adir").mkdir()
    (root / "adir.npz").mkdir()
    (root / "garbage.npz").write_bytes(b"PK\x03\x04 broken")
    shutil.copy(SHORT, root / "short.toml")
    shutil.copy(ROOT / "stickslip_mj" / "data" / "map_as-built.npz", root / "map.npz")
    if run_npz is not None:
        shutil.copy(run_npz, root / "run.npz")
    old = os.getcwd()
    os.chdir(root)
    try:
        yield root
    finally:
        os.chdir(old)
        shutil.rmtree(root, ignore_errors=True)


def check(argv: list[str], root: Path, capsys) -> int:
    """Run ``stickslip *argv`` in ``root`` and check the properties above; the exit status."""
    capsys.readouterr()
    before = _listing(root)
    would_run = False
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse: usage errors (2)
        rc = exc.code
    except WouldRun:
        rc, would_run = 0, True
    out, err = capsys.readouterr()
    event("accepted, would run" if would_run else f"exit {rc}")  # --hypothesis-show-statistics
    assert rc in (0, 2), (argv, rc, err)
    assert "Traceback" not in err, (argv, err)
    after = _listing(root)
    if rc == 0:
        _accepted_out_is_sound(argv)
    if would_run:  # a long job's estimate (commands._cost) is printed as its workers start
        err = "".join(f"{x}\n" for x in err.splitlines() if not x.startswith("estimate: "))
    if rc == 2 or would_run:
        assert err.count("\n") == (1 if rc == 2 else 0), (argv, err)
        assert after == before, (argv, set(after) ^ set(before))
        return rc
    hidden = [p for p in after if any(part.startswith(".") for part in Path(p).parts)]
    assert not hidden, (argv, hidden)
    if "--json" in argv:
        data = json.loads(out, parse_constant=_no_constant)
        assert _all_finite(data), (argv, out)
    return rc


def value(draw, valid: list[str], edges: list[str]) -> str:
    """A valid value four times in five, else an edge value (so whole vectors are often valid)."""
    return draw(st.sampled_from(valid if draw(st.sampled_from([True] * 4 + [False])) else edges))


def options(draw, table: dict[str, tuple[list[str], list[str]]], *, required=(), flags=()
            ) -> list[str]:
    """The ``required`` options of ``table`` and some of the others, with drawn values."""
    argv = []
    for name, (valid, edges) in table.items():
        if name in required or draw(st.booleans()):
            argv += [name, value(draw, valid, edges)]
    return argv + [f for f in flags if draw(st.booleans())]


PRESETS = (["nominal", "as-built"], ["bogus", ""])
DRIVE = {
    "--axis": (["x", "y", "theta"], ["z", ""]),
    "--direction": (["+", "-"], ["*", ""]),
    # A valid drive lasts at most 1 + 1 + 2 ms: the frequency must fit a cycle in 2 ms.
    "--frequency": (["800", "2000"], NUMBERS + ["30000", "100"]),
    "--amplitude": (["150", "100", "0", "-0"], NUMBERS + ["151"]),
    "--duration": (["0.002"], NUMBERS),
    "--soft-start": (["0.001", "0", "-0", "1e-300"], NUMBERS),
    "--settle": (["0.001", "0"], NUMBERS),
    "--preset": PRESETS,
    "--set": (["robot.contact.restitution=0.5", "numerics.timestep=1e-4"],
              ["robot.friction=nan", "numerics.timestep=1e-300", "numerics.timestep=inf",
               "robot.foot_radius=1e300", "numerics.timestep=1e-9",
               "robot.friction", "bogus=1", "=", ""]),
    "--out": (["out.npz", "new/deep/o.npz", "afile.npz"], OUTS),
}


@fuzz(50)
@given(data=st.data())
def test_drive(data, tmp_path, capsys):
    argv = ["drive", *options(data.draw, DRIVE, flags=("--json", "--contacts"), required=(
        "--axis", "--frequency", "--amplitude", "--duration", "--soft-start", "--settle"))]
    with _example_folder(tmp_path) as root:
        check(argv, root, capsys)


SCENARIOS = (["short.toml", "short", "physics_short"],
             ["missing.toml", "adir", "afile", "", "garbage.npz"])
NAVIGATE = {
    "--scenario": SCENARIOS,
    # Always given: without it a physics run would last the scenario's 20 s.
    "--t-end": (["0.01"], NUMBERS + ["0.005"]),
    "--model": (["kinematic", "physics"], ["quantum", ""]),
    "--controller": (["favoured", "whole-space"], ["x"]),
    "--seed": (["0", "3"], INTEGERS),
    "--out": (["out", "adir", "new/deep/o"], OUTS),
    "--preset": PRESETS,
}


@pytest.mark.slow
@fuzz(30)
@given(data=st.data())
def test_navigate(data, tmp_path, capsys):
    argv = ["navigate", *options(data.draw, NAVIGATE, required=("--scenario", "--t-end"),
                                 flags=("--json",))]
    with _example_folder(tmp_path) as root:
        check(argv, root, capsys)


THREADS = (["0", "1"], INTEGERS + ["257"])
CALIBRATE = {"--preset": PRESETS, "--out": (["out.npz", "new/deep/o.npz"], OUTS),
             "--grid": (["2", "10"], INTEGERS + ["1", "101"]), "--nthread": THREADS}


@fuzz(25)
@given(data=st.data())
def test_calibrate(data, tmp_path, capsys, long_jobs_replaced):
    argv = ["calibrate", *options(data.draw, CALIBRATE, flags=("--json",))]
    with _example_folder(tmp_path) as root:
        check(argv, root, capsys)


SPANS = ["nan", "inf", "-1", "0", "1e300", "abc", ""]
ERRORMAP = {
    "--plane": (["xy", "x-theta", "y-theta"], ["z", ""]),
    "--grid": (["2", "3"], INTEGERS + ["1", "65"]),
    "--preset": PRESETS,
    "--map": (["map.npz"], ["missing.npz", "adir", "afile", "garbage.npz", ""]),
    "--axis-points": (["2"], INTEGERS + ["101"]),
    "--margin": (["0.1", "0"], NUMBERS + ["11"]),
    "--out": (["out", "adir"], OUTS),
    "--nthread": THREADS,
}


@fuzz(30)
@given(data=st.data())
def test_errormap(data, tmp_path, capsys, long_jobs_replaced):
    draw = data.draw
    argv = ["errormap", *options(draw, ERRORMAP, required=("--plane", "--grid"),
                                 flags=("--json",))]
    if draw(st.booleans()):
        argv += ["--span", value(draw, ["0.001"], SPANS), value(draw, ["0.001"], SPANS)]
    with _example_folder(tmp_path) as root:
        check(argv, root, capsys)


RENDER = {
    "run": (["run.npz"], ["missing.npz", "adir", "afile", "garbage.npz", ""]),
    # Always given, small: the defaults make 300 frames of 640 x 480.
    "--video-seconds": (["0.5", "1"], NUMBERS + ["0.05", "3601"]),
    "--width": (["16", "20"], INTEGERS + NUMBERS + ["4097", "12.5"]),
    "--height": (["12"], INTEGERS + NUMBERS + ["4097"]),
    "--camera": (["top", "oblique"], ["side", ""]),
    "--fps": (["2", "1"], NUMBERS + ["241", "0.5"]),
    "--panels": (["2", "1"], INTEGERS + ["17"]),
    "--out": (["out", "adir"], OUTS),
}


@pytest.mark.slow
@fuzz(20)  # a valid render (EGL, matplotlib, ffmpeg) takes about a second
@given(data=st.data())
def test_render(data, tmp_path, capsys, run_npz):
    draw = data.draw
    table = dict(RENDER)
    run = value(draw, *table.pop("run"))
    argv = ["render", run, *options(draw, table, required=("--video-seconds", "--width",
                                                           "--height"),
                                    flags=("--json", "--no-video"))]
    with _example_folder(tmp_path, run_npz) as root:
        check(argv, root, capsys)


DEMO = {
    "--out": (["out", "adir"], OUTS),
    "--preset": PRESETS,
    "--scenario": SCENARIOS,
    "--t-end": (["0.01", "1"], NUMBERS + ["0.005"]),
}


@fuzz(25)
@given(data=st.data())
def test_demo(data, tmp_path, capsys, long_jobs_replaced):
    argv = ["demo", *options(data.draw, DEMO, flags=("--json", "--no-video"))]
    with _example_folder(tmp_path) as root:
        check(argv, root, capsys)


# -- scenario files ----------------------------------------------------------------------------

BASE = tomllib.loads(SHORT.read_text())
BASE["physics"] = {"control_period": 0.01, "t_end": 0.05, "preset": "as-built",
                   "record_every": 50, "stop_distance": 0.0, "u_max_cap": [0.01, 0.01, math.inf]}
BASE["camera"] = {"kind": "none", "rate": 25.0}
BASE["estimator"] = {"kind": "none"}
EDGE_VALUES = [math.nan, math.inf, -math.inf, -0.0, 0, 1e-300, 1e300, -1, 10**30, 5e-324, True,
               "text", "", [], {}, [1.0, 2.0], {"a": 1}]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}"
                               for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML text of ``data``: top-level values first, then tables, then arrays of tables."""
    lines, tables, arrays = [], [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{json.dumps(k)} = {_toml_value(v)}")
    for k, v in tables:
        lines.append(f"[{json.dumps(k)}]")
        lines += [f"{json.dumps(str(a))} = {_toml_value(b)}" for a, b in v.items()]
    for k, v in arrays:
        for item in v:
            lines.append(f"[[{json.dumps(k)}]]")
            lines += [f"{json.dumps(str(a))} = {_toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def _places(data) -> list[tuple]:
    """Paths (tuples of keys and indices) to every value and container of a scenario dict."""
    out = []

    def walk(node, path):
        out.append(path)
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, (*path, i))

    walk(data, ())
    return out


def _mutate(data: dict, draw) -> dict:
    d = json.loads(json.dumps(data, allow_nan=True))  # a deep copy (inf and nan survive)
    for _ in range(draw(st.integers(1, 3))):
        places = _places(d)
        path = draw(st.sampled_from(places))
        parent = d
        for key in path[:-1]:
            parent = parent[key]
        node = parent[path[-1]] if path else d
        kind = draw(st.sampled_from(["unknown key", "edge value", "delete", "duplicate"]))
        if kind == "unknown key" and isinstance(node, dict):
            node[draw(st.sampled_from(["colour", "Radius", "extra", ""]))] = 1
        elif kind == "delete" and path:
            del parent[path[-1]]
        elif kind == "duplicate" and isinstance(node, list) and node:
            node.append(json.loads(json.dumps(node[0], allow_nan=True)))
        elif path:
            parent[path[-1]] = draw(st.sampled_from(EDGE_VALUES))
    return d


@fuzz(40)
@given(data=st.data())
def test_scenario_files(data, tmp_path, capsys):
    scenario = _mutate(BASE, data.draw)
    with _example_folder(tmp_path) as root:
        (root / "fuzz.toml").write_text(to_toml(scenario))
        check(["navigate", "--model", "kinematic", "--scenario", "fuzz.toml", "--out", "out",
               "--json"], root, capsys)


def test_the_toml_writer_round_trips():
    """The scenario files above are what the mutated dicts say."""
    text = to_toml(BASE)
    back = tomllib.loads(text)
    assert back["obstacles"] == BASE["obstacles"] and back["physics"] == BASE["physics"]
    assert back["robot"] == BASE["robot"]


# -- stored intermediate results: resume task files ----------------------------------------------

def _study_store(folder: Path):
    """A resume store of a one-robot study with one kept row (made, not simulated)."""
    import numpy as np

    from stickslip_mj.apps.study import RobotRow, run_robot, study_settings, study_tasks
    from stickslip_mj.core.resume import ResumeStore

    settings = study_settings("physics_short", t_end=0.02, grid=2, axis_points=2)
    store = ResumeStore(folder, run_robot, study_tasks([0], settings), RobotRow,
                        settings=settings.words())
    store.save(0, RobotRow(
        seed=0, laws=settings.laws, u_limits=np.array([0.02, 0.02, 3.0]),
        u_max=np.array([0.01, 0.0, 1.0]), c_sum=np.array([0.5, np.nan, 0.5]),
        exists=np.array([True, False, True]), u_max_used=np.array([0.01, 0.01, 1.0]),
        u_max_source="calibration", time_to_100um=np.array([0.015, np.nan]),
        final_distance=np.array([5e-5, 0.012]), min_clearance=np.array([1e-3, 1e-3]),
        collided=np.array([False, True])))
    return store


@pytest.fixture(scope="module")
def study_store(tmp_path_factory):
    return _study_store(tmp_path_factory.mktemp("resume") / "r")


ARRAY_EDGES = ["nan", "inf", "-1", "1e300", "float32", "int64", "bool", "text", "complex",
               "short", "long", "2-d", "scalar", "empty"]


def _quiet_cast(a, dtype):
    """``a`` cast to ``dtype``; a NaN kept in a task row (a robot that never arrived) casts to
    some integer with numpy's RuntimeWarning, which the suite's filterwarnings would raise."""
    import numpy as np

    with np.errstate(invalid="ignore"):
        return a.astype(dtype)


def _edge_array(a, kind: str):
    import numpy as np

    return {"nan": lambda: np.where(np.arange(a.size) == 0, np.nan, a.astype(float)),
            "inf": lambda: np.full(a.shape, np.inf), "-1": lambda: np.full(a.shape, -1.0),
            "1e300": lambda: np.full(a.shape, 1e300), "float32": lambda: a.astype(np.float32),
            "int64": lambda: _quiet_cast(a, np.int64), "bool": lambda: a.astype(bool),
            "text": lambda: a.astype(str), "complex": lambda: a.astype(complex),
            "short": lambda: a[:-1], "long": lambda: np.concatenate([a, a[:1]]),
            "2-d": lambda: a[None], "scalar": lambda: np.asarray(a.flat[0]),
            "empty": lambda: a[:0]}[kind]()


FIELD_EDGES = [None, True, -1, 5, 1.5, "x", "", [], {}, ["favoured"], 10**30, math.nan]


@fuzz(60)
@given(data=st.data())
def test_resume_task_files(data, study_store, tmp_path_factory):
    """Every edit of a kept task file is refused in one line naming it, or is a sound row."""
    import numpy as np

    from stickslip_mj.apps.study import RobotRow, run_robot
    from stickslip_mj.core.errors import UserError
    from stickslip_mj.core.files import read_npz, write_npz
    from stickslip_mj.core.resume import ResumeStore

    draw = data.draw
    folder = tmp_path_factory.mktemp("edit") / "r"
    shutil.copytree(study_store.path, folder)
    store = ResumeStore(folder, run_robot, study_store.specs, RobotRow)
    path = store.file(0)
    raw = read_npz(path, what="x", format="stickslip_mj.sweep_task", version=2)
    header, arrays = dict(raw.header), dict(raw.arrays)
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["array", "field", "header", "drop", "bytes", "folder"]))
        if kind == "array":
            name = draw(st.sampled_from(sorted(arrays)))
            arrays[name] = _edge_array(arrays[name], draw(st.sampled_from(ARRAY_EDGES)))
        elif kind == "field":
            name = draw(st.sampled_from(sorted(header["fields"])))
            header["fields"] = dict(header["fields"], **{name: draw(st.sampled_from(FIELD_EDGES))})
        elif kind == "header":
            name = draw(st.sampled_from(["fingerprint", "index", "tasks", "names", "tuples"]))
            header[name] = draw(st.sampled_from(FIELD_EDGES))
        elif kind == "drop":
            arrays.pop(draw(st.sampled_from(sorted(arrays))), None)
    write_npz(path, header["format"], header["version"], header, arrays)
    if kind == "bytes":
        path.write_bytes(path.read_bytes()[:draw(st.integers(0, 400))])
    elif kind == "folder":
        path.unlink()
        path.mkdir()
    try:
        row = store.load(0)
    except UserError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc), str(exc)
        return
    # Accepted: a row the study can believe (the schema's own ranges and flags).
    t_end = study_store.specs[0].settings.t_end
    t = row.time_to_100um
    assert row.seed == 0 and row.laws == study_store.specs[0].settings.laws
    assert np.all(np.isnan(t) | ((t >= 0) & (t <= t_end))) and row.collided.dtype == bool
    assert np.all(row.final_distance >= 0) and np.all(row.u_limits > 0)


# -- stored intermediate results: team member files ----------------------------------------------

def _member_arrays():
    import numpy as np

    n, dt, every = 3, 2e-6, 5
    return (dict(t=np.arange(n) * dt * every, pose=np.zeros((n, 3)), height=np.full(n, 0.0155),
                 leg_deflection=np.zeros((n, 6)), voltage=np.zeros((n, 6)),
                 quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))),
            dict(preset="as-built", model_hash="0" * 64, timestep=dt, record_every=every,
                 kind="closed-loop", controller="favoured", scenario="swap3"))


TEAM_EDGES = {"robot": [0, 1, 2, 3, 5, -1, None, True, 1.0, "0"],
              "robots": [1, 2, 3, 4, 0, None, True, "3"],
              "run": ["a" * 32, "b" * 32, None, "", "xyz", 7],
              "controller": ["favoured", "whole-space", None],
              "record_every": [5, 10]}


@fuzz(40)
@given(data=st.data())
def test_team_member_files(data, tmp_path_factory):
    """A set of robot files is replayed only as the robots of one run, each in its place."""
    from stickslip_mj.core.errors import UserError
    from stickslip_mj.core.files import write_npz
    from stickslip_mj.physics.trajectory import Trajectory
    from stickslip_mj.render.replay import check_team

    draw = data.draw
    folder = tmp_path_factory.mktemp("team")
    n = draw(st.integers(1, 3))
    arrays, meta = _member_arrays()
    paths = []
    for k in range(n):
        m = dict(meta, robot=k, robots=n, run="a" * 32) if n > 1 else dict(meta)
        for key in draw(st.lists(st.sampled_from(sorted(TEAM_EDGES)), max_size=2)):
            m[key] = draw(st.sampled_from(TEAM_EDGES[key]))
        m = {k2: v for k2, v in m.items() if v is not None}
        paths.append(folder / f"r{k}.npz")
        write_npz(paths[-1], "stickslip_mj.trajectory", 1, dict(meta=m), arrays)
    try:
        trajs = [Trajectory.load(p) for p in paths]
        check_team(trajs)
    except UserError as exc:
        assert "\n" not in str(exc)
        return
    metas = [t.meta for t in trajs]
    if n == 1:
        assert "robots" not in metas[0]
    else:
        assert [m["robot"] for m in metas] == list(range(n))
        assert all(m["robots"] == n for m in metas)
        for key in ("run", "controller", "record_every"):
            assert len({str(m.get(key)) for m in metas}) == 1, key


# -- paths: long, special, empty ------------------------------------------------------------------

PATHS = ["a" * 255, "a" * 256, "é" * 128, "d/" + "a" * 300, "/dev/null", "/dev/zero", "fifo",
         "loop", "", " ", ".", "..", "adir", "afile", "new/deep", "x" * 2000 + "/" + "y" * 2100]
PATH_COMMANDS = {
    "--scenario": ["navigate", "--model", "kinematic", "--t-end", "0.01", "--out", "o"],
    "--out": ["calibrate", "--grid", "2"],
    "--resume": ["calibrate", "--grid", "2", "--out", "m.npz"],
    "--map": ["errormap", "--plane", "xy", "--grid", "2"],
    "RUN.npz": ["render", "--no-video", "--width", "16", "--height", "12", "--panels", "1"],
}


@fuzz(40)
@given(data=st.data())
def test_paths(data, tmp_path, capsys, long_jobs_replaced):
    """Any path on any path option: refused in one line before any work, or taken."""
    draw = data.draw
    flag = draw(st.sampled_from(sorted(PATH_COMMANDS)))
    p = draw(st.sampled_from(PATHS))
    with _example_folder(tmp_path) as root:
        os.mkfifo(root / "fifo")
        os.symlink("loop", root / "loop")  # a link to itself: stat fails with ELOOP
        argv = [*PATH_COMMANDS[flag], *([p] if flag == "RUN.npz" else [flag, p])]
        rc = check(argv, root, capsys)
    if p in ("fifo", "/dev/zero", "a" * 256, "é" * 128, "d/" + "a" * 300, "loop"):
        assert rc == 2, (argv, rc)


# -- the environment's keywords and actions -------------------------------------------------------

ENV_KEYWORDS = {
    "width": ([16, 480], [0, -1, 4097, 2.5, True, "480", None, math.nan]),
    "height": ([16], [0, 10**6, 1.0, False]),
    "nthread": ([0, 1, 2], [-1, 257, True, 1.5, "1"]),
    "t_end": ([None, 0.05, 0.02], [True, False, "0.1", math.nan, math.inf, -1.0, 0.0, 1e-9]),
    "velocity": ([True, False], ["no", "yes", 1, 0, None]),
    "collision_penalty": ([None, 0.0, 10.0], [-1.0, math.inf, "1", True]),
    "preset": ([None, "nominal"], ["bogus", 3, ""]),
    "action": (["velocity", "drive"], ["torque", 1, None]),
    "render_mode": ([None, "rgb_array"], ["human", 1]),
    "model": (["physics", "surrogate"], ["Physics", "", None, 3]),
}


@fuzz(40)
@given(data=st.data())
def test_environment_keywords(data):
    """Every keyword is checked at construction: a UserError in one line, or a usable env."""
    pytest.importorskip("gymnasium")
    from stickslip_mj.apps import env as E
    from stickslip_mj.core.errors import UserError

    draw = data.draw
    kw = {}
    for name, (valid, edges) in ENV_KEYWORDS.items():
        if draw(st.booleans()):
            kw[name] = draw(st.sampled_from(valid if draw(st.booleans()) else edges))
    try:
        env = E.NavigateEnv(scenario="physics_short", **kw)
    except UserError as exc:
        assert "\n" not in str(exc)
        return
    try:
        assert 1 <= env.size[0] <= 4096 and 1 <= env.size[1] <= 4096
        assert isinstance(env.velocity, bool)
    finally:
        env.close()


@pytest.fixture(scope="module")
def stepping_env():
    pytest.importorskip("gymnasium")
    from stickslip_mj.apps import env as E

    env = E.NavigateEnv(scenario="physics_short", t_end=0.5)
    yield env
    env.close()


ACTION_EDGES = [0.0, -0.0, 1e-308, 5e-324, -1e-308, 1.0, -1.0, 1e300, math.nan, math.inf, 0.5]


@fuzz(15)
@given(data=st.data())
def test_environment_actions(data, stepping_env):
    """Any action: refused by dtype, size or finiteness in one line, or a finite observation."""
    import numpy as np

    from stickslip_mj.core.errors import UserError

    draw = data.draw
    env = stepping_env
    env.reset(seed=0)
    kind = draw(st.sampled_from(["real", "complex", "text", "bool", "object", "size"]))
    a = np.array([draw(st.sampled_from(ACTION_EDGES)) for _ in range(3)])
    a = {"real": a, "complex": a + 1j, "text": a.astype(str), "bool": a > 0,
         "object": np.array([None, 1, 2], object), "size": a[:2]}[kind]
    try:
        obs, reward, *_ = env.step(a)
    except UserError as exc:
        assert "\n" not in str(exc)
        assert kind != "real" or not np.isfinite(a).all(), (a, str(exc))
        return
    assert kind == "real" and np.isfinite(obs).all() and math.isfinite(reward)
