"""Every data file the package reads refuses every corrupt field with one line naming it.

Each file type starts from a valid file (a short trajectory recorded here, the shipped as-built
inverse map, a shipped error map); every header field found in it (walked, so a field a writer
adds is covered without editing this file) and every array is mutated in turn, and each mutation
must be refused with a UserError whose one-line message names the file and the field.
"""

import json
import pathlib
import re

import numpy as np
import pytest

from stickslip_mj.cli import main
from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import NpzData, atomic_savez, read_npz, shipped, write_npz
from stickslip_mj.core.schema import Array, Num, Schema
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap_result import ErrorMapResult
from stickslip_mj.maps.whole_space import WholeSpaceData
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.physics.trajectory import Trajectory

HUGE = 1e300


# ------------------------------------------------------------------------------ the file types

def _trajectory_source(nominal, folder: pathlib.Path) -> pathlib.Path:
    (tr,) = run_open_loop(nominal, {Axis.X: AxisCommand.stepping(800, 150, 1)}, 0.001,
                          contacts=True)
    # Every meta field the package writes: the recorder's (above), the drive command's and the
    # closed-loop episodes' (world, goal, controller, ...).
    meta = dict(tr.meta, axis="x", direction=1, frequency=800.0, amplitude=150.0,
                control_period=0.01,
                world={"workspace": {"center": [0.0, 0.0], "radius": 0.06},
                       "obstacles": [{"center": [-0.02, -0.02], "radius": 0.008}],
                       "robot_radius": 0.015},
                goal=[0.01, 0.02, 0.5], controller="favoured", scenario="test",
                u_max=[0.02, 0.02, 3.0], u_max_source="calibration")
    return Trajectory(**{**tr.__dict__, "meta": meta}).save(folder / "run.npz")


class Kind:
    """One file type: how to make a valid file and how to load one."""

    def __init__(self, name, what, source, load, monotone):
        self.name, self.what, self.source, self.load, self.monotone = (
            name, what, source, load, monotone)


KINDS = {
    "trajectory": Kind("trajectory", "trajectory file", _trajectory_source,
                       lambda p, built: Trajectory.load(p), ("t",)),
    "inverse map": Kind("inverse map", "inverse map",
                        lambda nominal, folder: shipped("map", "as-built"),
                        lambda p, built: InverseMap.load(p, built), ("frequency",)),
    "error map": Kind("error map", "error map",
                      lambda nominal, folder: shipped("errormap", "as-built", "x-theta"),
                      lambda p, built: ErrorMapResult.load(p, built=built),
                      ("grid_a", "grid_b")),
    "whole-space map": Kind("whole-space map", "whole-space map",
                            lambda nominal, folder: shipped("whole", "as-built"),
                            lambda p, built: WholeSpaceData.load(p, built=built), ()),
}


@pytest.fixture(scope="module")
def sources(nominal, tmp_path_factory):
    folder = tmp_path_factory.mktemp("sources")
    return {name: kind.source(nominal, folder) for name, kind in KINDS.items()}


def _raw(path: pathlib.Path) -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(str(arrays.pop("header"))), arrays


def _write(path: pathlib.Path, header, arrays: dict, *, raw_header=None) -> pathlib.Path:
    entries = dict(arrays)
    entries["header"] = np.array(json.dumps(header)) if raw_header is None else raw_header
    np.savez(path, **entries)  # plain numpy: may pickle, may hold anything
    return path


# ------------------------------------------------------------------------- the header mutations

def _leaves(node, path=""):
    """(path, value) of every field below ``node``, containers included, as messages name them."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        sub = (f"{path}.{key}" if path else key) if isinstance(node, dict) else f"{path}[{key}]"
        yield sub, value
        if isinstance(value, (dict, list)):
            yield from _leaves(value, sub)


def _steps(path: str) -> list:
    out = []
    for part in path.split("."):
        name, *idx = part.replace("]", "").split("[")
        out += [name, *map(int, idx)]
    return out


def _mutated(header: dict, path: str, value) -> dict:
    head = json.loads(json.dumps(header))
    *up, last = _steps(path)
    node = head
    for s in up:
        node = node[s]
    node[last] = value
    return head


def _mutations(value) -> list:
    """Wrong type, non-finite, out of range: what every field of its type must refuse."""
    if isinstance(value, bool):
        return ["text", 1]
    if isinstance(value, (int, float)):
        return ["text", float("nan"), -HUGE, True]
    if isinstance(value, str):
        return [5, ""]
    return ["text"]  # an object or a list


def _header_cases():
    # Collected at import from the shipped files and a trajectory header of the same layout.
    cases = []
    for name, kind in KINDS.items():
        if name == "trajectory":
            header = {"format": "stickslip_mj.trajectory", "version": 1, "meta": dict(
                preset="nominal", model_hash="0" * 64, timestep=2e-6, record_every=5,
                kind="open-loop", soft_start=0.0, axis="x", direction=1, frequency=800.0,
                amplitude=150.0, control_period=0.01,
                world={"workspace": {"center": [0.0, 0.0], "radius": 0.06},
                       "obstacles": [{"center": [-0.02, -0.02], "radius": 0.008}],
                       "robot_radius": 0.015},
                goal=[0.01, 0.02, 0.5], controller="favoured", scenario="test",
                u_max=[0.02, 0.02, 3.0], u_max_source="calibration"),
                "engine": {"mujoco": "4.0.1", "numpy": "2.4.6", "scipy": "1.17.1"}}
        else:
            header = _raw(kind.source(None, None))[0]
        for path, value in _leaves(header):
            for bad in _mutations(value):
                cases.append(pytest.param(name, path, bad, id=f"{name}:{path}={bad!r}"))
    return cases


def _field_named(path: str) -> str:
    if path in ("format", "version"):
        return path
    if path.startswith("constraint.axes["):  # a fixed list, named as a whole
        return "header field constraint.axes "
    return f"header field {path} "


def _refused(kind: Kind, path: pathlib.Path, built) -> str:
    with pytest.raises(UserError) as info:
        kind.load(path, built)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


@pytest.mark.parametrize("kind", KINDS)
def test_an_unchanged_rewrite_loads(kind, sources, as_built, tmp_path):
    # The mutation tests below rewrite the file; unmutated, the rewrite must load (else they
    # would pass for the wrong reason).
    header, arrays = _raw(sources[kind])
    KINDS[kind].load(_write(tmp_path / "same.npz", header, arrays), as_built)


def test_the_trajectory_header_layout_is_the_recorded_one(sources):
    # _header_cases walks a trajectory header written out above; it must hold the same fields as
    # the one the package records, so that no recorded field escapes the walk.
    header = _raw(sources["trajectory"])[0]
    listed = [c.values[1] for c in _header_cases() if c.values[0] == "trajectory"]
    assert {p for p, _ in _leaves(header)} == set(listed)


@pytest.mark.parametrize(("kind", "field", "bad"), _header_cases())
def test_every_header_field_is_checked(kind, field, bad, sources, as_built, tmp_path):
    header, arrays = _raw(sources[kind])
    path = _write(tmp_path / "bad.npz", _mutated(header, field, bad), arrays)
    msg = _refused(KINDS[kind], path, as_built)
    assert _field_named(field) in msg, msg


def _array_cases():
    cases = []
    shapes = {"trajectory": ("t", "pose", "height", "leg_deflection", "voltage", "quat",
                             "contact_force"),
              "inverse map": ("frequency", "velocity", "repeat", "scan_velocity"),
              "error map": ("grid_a", "grid_b", "requested", "performed", "axis_requested",
                            "axis_performed", "axis_spread", "u_max", "c", "c_scaled")}
    for kind, names in shapes.items():
        for name in names:
            for how in ("missing", "extra axis", "one fewer", "nan", "inf", "huge", "-huge",
                        "text", "pickled"):
                if (name, how) != ("contact_force", "missing"):  # optional: see below
                    cases.append(pytest.param(kind, name, how, id=f"{kind}:{name}:{how}"))
        for name in KINDS[kind].monotone:
            cases.append(pytest.param(kind, name, "swapped", id=f"{kind}:{name}:swapped"))
    return cases


def _mutate_array(a: np.ndarray, how: str):
    a = np.array(a)
    flat = a.reshape(-1)
    if how == "extra axis":
        return a[..., None]
    if how == "one fewer":
        return a[:-1]
    if how == "text":
        return np.full(a.shape, "x")
    if how == "pickled":
        return np.array([object()] * a.size, dtype=object).reshape(a.shape)
    if how == "swapped":
        flat[[0, 1]] = flat[[1, 0]]
        return a
    flat[0] = {"nan": np.nan, "inf": np.inf, "huge": HUGE, "-huge": -HUGE}[how]
    return a


@pytest.mark.parametrize(("kind", "name", "how"), _array_cases())
def test_every_array_is_checked(kind, name, how, sources, as_built, tmp_path):
    header, arrays = _raw(sources[kind])
    assert name in arrays
    if how == "missing":
        del arrays[name]
    else:
        arrays[name] = _mutate_array(arrays[name], how)
    msg = _refused(KINDS[kind], _write(tmp_path / "bad.npz", header, arrays), as_built)
    assert f"'{name}'" in msg, msg


def test_contact_force_is_optional(sources, tmp_path):
    # A run without contact sensing records none.
    header, arrays = _raw(sources["trajectory"])
    del arrays["contact_force"]
    assert Trajectory.load(_write(tmp_path / "t.npz", header, arrays)).contact_force is None


@pytest.mark.parametrize("kind", KINDS)
def test_broken_containers_are_refused(kind, sources, as_built, tmp_path):
    src = sources[kind]
    k = KINDS[kind]
    header, arrays = _raw(src)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    assert "corrupt" in _refused(k, cut, as_built)
    text = tmp_path / "text.npz"
    text.write_text("not an npz file\n")
    assert "not a complete .npz" in _refused(k, text, as_built)
    npy = tmp_path / "array.npz"
    with open(npy, "wb") as f:
        np.save(f, np.zeros(3))
    assert "corrupt" in _refused(k, npy, as_built)
    assert "does not exist" in _refused(k, tmp_path / "none.npz", as_built)
    cases = {
        "no 'header' entry": dict(raw_header=None, drop=True),
        "not valid JSON": dict(raw_header=np.array("{not json")),
        "not a JSON object": dict(raw_header=np.array("[1, 2]")),
        "not one text string": dict(raw_header=np.array([1.0, 2.0])),
    }
    for expect, how in cases.items():
        path = tmp_path / "h.npz"
        if how.get("drop"):
            np.savez(path, **arrays)
        else:
            _write(path, None, arrays, raw_header=how["raw_header"])
        assert expect in _refused(k, path, as_built)
    path = _write(tmp_path / "h.npz", None, arrays, raw_header=np.array([object()], object))
    assert "pickled" in _refused(k, path, as_built)
    for field, value, expect in (("format", "stickslip_mj.other", "is not a stickslip_mj"),
                                 ("version", 2, "has format version 2"),
                                 ("version", "1", "has format version '1'")):
        path = _write(tmp_path / "v.npz", {**header, field: value}, arrays)
        assert expect in _refused(k, path, as_built)
    path = _write(tmp_path / "x.npz", header, {**arrays, "stray": np.zeros(2)})
    assert "unexpected array 'stray'" in _refused(k, path, as_built)


# --------------------------------------------------------------------- the reported symptoms

def _inverse_map_with(tmp_path, as_built, grid=None, arrays=None) -> pathlib.Path:
    header, data = _raw(shipped("map", "as-built"))
    header["grid"].update(grid or {})
    data.update(arrays or {})
    return _write(tmp_path / "m.npz", header, data)


def test_inverse_map_ranges(tmp_path, as_built):
    path = _inverse_map_with(tmp_path, as_built, grid=dict(amplitude=-150.0))
    with pytest.raises(UserError) as info:
        InverseMap.load(path, as_built)
    assert str(info.value) == (f"inverse map {path}: header field grid.amplitude = -150 is out "
                               f"of range (0, 150] V")
    for grid, expect in ((dict(amplitude=150.5), "grid.amplitude = 150.5 is out of range"),
                         (dict(scan_rate=0.0), "grid.scan_rate = 0 is out of range (0, "),
                         (dict(n=9), "(from header field grid.n)"),
                         (dict(f_high=1100.0), "array 'frequency' spans 50-1200 Hz"),
                         (dict(timing=dict(soft_start=0.03, settle=0.04)),
                          "grid.timing.window is missing")):
        path = _inverse_map_with(tmp_path, as_built, grid=grid)
        with pytest.raises(UserError, match="^inverse map .*" + _re(expect)):
            InverseMap.load(path, as_built)
    _, data = _raw(shipped("map", "as-built"))
    v = data["velocity"].copy()
    v[2, 3, 1] = 1e300
    path = _inverse_map_with(tmp_path, as_built, arrays=dict(velocity=v))
    with pytest.raises(UserError, match=_re("array 'velocity' value 1e+300 at [2, 3, 1] is out "
                                            "of range [-1, 1] m/s")):
        InverseMap.load(path, as_built)
    # the top of the frequency table must be drivable at the map's amplitude (flyback limit)
    path = _inverse_map_with(tmp_path, as_built, grid=dict(f_high=5000.0),
                             arrays=dict(frequency=np.linspace(50, 5000, 10)))
    with pytest.raises(UserError, match="cannot be driven to its top"):
        InverseMap.load(path, as_built)
    # a half-direction that moves the wrong way: the map's own check, now naming the file
    v = data["velocity"].copy()
    v[0, 0, 0] = -v[0, 0, 0]
    path = _inverse_map_with(tmp_path, as_built, arrays=dict(velocity=v))
    with pytest.raises(UserError, match=f"^inverse map {_re(str(path))}: calibration of x"):
        InverseMap.load(path, as_built)


def _re(text: str) -> str:
    return re.escape(text)


@pytest.mark.parametrize("grid", [dict(amplitude=-150.0), dict(scan_rate=0.0), None])
def test_errormap_cli_refuses_a_bad_map_in_one_line(tmp_path, as_built, capsys, grid):
    # On main a negative amplitude made `errormap` report u_max 1.15 mm/s with exit 0, and a
    # frequency table that is not increasing crashed it with a traceback.
    if grid is None:
        _, data = _raw(shipped("map", "as-built"))
        f = data["frequency"].copy()
        f[[3, 4]] = f[[4, 3]]
        path = _inverse_map_with(tmp_path, as_built, arrays=dict(frequency=f))
    else:
        path = _inverse_map_with(tmp_path, as_built, grid=grid)
    rc = main(["errormap", "--preset", "as-built", "--plane", "xy", "--grid", "2",
               "--axis-points", "2", "--map", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert "inverse map" in err and ("grid." in err or "strictly increasing" in err), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("field", "value"), [
    ("record_every", "5"), ("record_every", 0), ("record_every", 5.0), ("timestep", "2e-06"),
    ("timestep", 0.0), ("preset", 3), ("model_hash", None), ("world", [1, 2]),
])
def test_trajectory_meta_used_later_is_checked_at_load(sources, tmp_path, field, value):
    header, arrays = _raw(sources["trajectory"])
    header["meta"][field] = value
    path = _write(tmp_path / "t.npz", header, arrays)
    with pytest.raises(UserError, match=_re(f"header field meta.{field} ")):
        Trajectory.load(path)


def test_trajectory_consistency(sources, tmp_path):
    header, arrays = _raw(sources["trajectory"])
    cases = []
    t = arrays["t"].copy()
    t[5:] += 1e-6  # a clock jump
    cases.append((dict(t=t), "array 't' steps by"))
    q = arrays["quat"].copy()
    q[3] *= 0.99
    cases.append((dict(quat=q), "array 'quat' row 3 has norm"))
    pose = arrays["pose"].copy()
    pose[4:, 2] += 0.1
    cases.append((dict(pose=pose), "disagrees with the yaw of 'quat'"))
    pose = arrays["pose"].copy()
    pose[7:, 0] += 1e-4  # 0.1 mm in 10 us: 10 m/s
    cases.append((dict(pose=pose), "implies a body speed of 10 m/s"))
    cf = arrays["contact_force"].copy()
    cf[2, 1, 0] = -0.1
    cases.append((dict(contact_force=cf), "array 'contact_force' value -0.1 at [2, 1, 0]"))
    for change, expect in cases:
        path = _write(tmp_path / "t.npz", header, {**arrays, **change})
        with pytest.raises(UserError, match=_re(expect)):
            Trajectory.load(path)
    meta = dict(header["meta"], control_period=0.012345)
    path = _write(tmp_path / "t.npz", {**header, "meta": meta}, arrays)
    with pytest.raises(UserError, match="meta.control_period = 0.012345 s is not a multiple"):
        Trajectory.load(path)


def test_error_map_consistency(tmp_path, as_built):
    header, arrays = _raw(shipped("errormap", "as-built", "x-theta"))
    req = arrays["requested"].copy()
    req[1, 2, 1] = 1e-3  # a y component in the x-theta plane
    ax = arrays["axis_requested"].copy()
    ax[0, 1] = ax[0, 0]
    cs = arrays["c_scaled"].copy()
    cs[0, 0] *= 1.01
    con = json.loads(json.dumps(header["constraint"]))
    con["exists"][1] = False
    for change, head, expect in (
            (dict(requested=req), header, "array 'requested' at [1, 2]"),
            (dict(axis_requested=ax), header, "array 'axis_requested' row 0"),
            (dict(c_scaled=cs), header, "header field constraint.c_scaled"),
            ({}, {**header, "constraint": con}, "array 'c' column 1 (y)"),
            ({}, {**header, "plane": "xy"},
             f"array 'grid_b' reaches |u_y| = {np.abs(arrays['grid_b']).max():g} m/s"),
    ):
        path = _write(tmp_path / "e.npz", head, {**arrays, **change})
        with pytest.raises(UserError, match=_re(expect)):
            ErrorMapResult.load(path)


def test_error_map_provenance_is_checked_against_the_model(tmp_path, nominal, as_built):
    path = shipped("errormap", "as-built", "x-theta")
    ErrorMapResult.load(path, built=as_built)
    with pytest.raises(UserError, match="was measured for preset 'as-built'"):
        ErrorMapResult.load(path, built=nominal)
    header, arrays = _raw(path)
    header["provenance"]["numerics"] = dict(_raw(shipped("map", "as-built"))[0]["numerics"],
                                            iterations=7)
    bad = _write(tmp_path / "e.npz", header, arrays)
    with pytest.raises(UserError, match="with other numerical settings"):
        ErrorMapResult.load(bad, built=as_built)


# ------------------------------------------------------------------------------- the toolkit

def test_write_npz_round_trip_and_refusals(tmp_path):
    path = write_npz(tmp_path / "d.npz", "test.format", 3, {"a": 1, "b": [1.5, None]},
                     {"x": np.arange(4.0)})
    data = read_npz(path, what="test file", format="test.format", version=3)
    assert data.header == {"format": "test.format", "version": 3, "a": 1, "b": [1.5, None],
                           "engine": engine.versions()}
    np.testing.assert_array_equal(data.arrays["x"], np.arange(4.0))
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]  # no temporary left behind
    with pytest.raises(ValueError, match="never Python objects"):
        write_npz(tmp_path / "o.npz", "f", 1, {}, {"x": np.array([object()])})
    with pytest.raises(ValueError, match="never Python objects"):
        write_npz(tmp_path / "o.npz", "f", 1, {}, {"header": np.zeros(1)})
    with pytest.raises(ValueError, match="disagrees"):
        write_npz(tmp_path / "o.npz", "f", 1, {"version": 2}, {})
    with pytest.raises(UserError, match="has format version 3; this build reads 4; remake it"):
        read_npz(path, what="test file", format="test.format", version=4, hint="remake it")
    raw = atomic_savez(tmp_path / "raw.npz", {"y": np.ones(2)})
    with pytest.raises(UserError, match="no 'header' entry"):
        read_npz(raw, what="test file", format="test.format", version=3)


def test_schema_dimensions_and_messages(tmp_path):
    schema = Schema(what="test file", format="f", version=1,
                    fields=(Num("n", 2, 10, integer=True, dim="n"),
                            Num("gain", 0, 1, "V", lo_open=True)),
                    arrays=(Array("x", ("n",), increasing=True), Array("y", ("n", 2), 0, (1, 2),
                                                                       ("m", "s"))))

    def check(header, arrays):
        return schema.validate(NpzData(tmp_path / "f.npz", {"format": "f", "version": 1,
                                                            **header}, arrays))

    ok = dict(x=np.arange(3.0), y=np.zeros((3, 2)))
    assert check(dict(n=3, gain=0.5), ok).arrays["x"].dtype == np.float64
    for header, arrays, expect in (
            (dict(n=3, gain=0), ok, "header field gain = 0 is out of range (0, 1] V"),
            (dict(n=3.0, gain=1), ok, "header field n = 3 is not an integer; give an integer in "
                                       "[2, 10]"),
            (dict(n=1, gain=1), ok, "header field n = 1 is out of range [2, 10]"),
            (dict(gain=1), ok, "header field n is missing"),
            (dict(n=4, gain=1), ok, "array 'x' has shape (3,); expected (n,) with n = 4 "
                                    "(from header field n)"),
            (dict(n=3, gain=1), dict(ok, y=np.full((3, 2), 1.5)),
             "array 'y' value 1.5 at [0, 0] is out of range [0, 1] m"),
            (dict(n=3, gain=1), dict(ok, x=np.array([0.0, 2.0, 2.0])),
             "array 'x' is not strictly increasing: [2] = 2 after [1] = 2"),
    ):
        with pytest.raises(UserError) as info:
            check(header, arrays)
        assert str(info.value) == f"test file {tmp_path / 'f.npz'}: {expect}"


def test_shipped_lookup():
    assert shipped("map", "nominal").name == "map_nominal.npz"
    assert shipped("errormap", "as-built", "xy").name == "errormap_as-built_xy.npz"
    assert shipped("whole", "as-built").name == "whole_as-built.npz"
    assert shipped("map", "nominal").is_file() and shipped("whole", "nominal").is_file()
    for args in (("maps", "nominal"), ("map", "nominal", "xy"), ("errormap", "nominal"),
                 ("whole", "nominal", "xy")):
        with pytest.raises(ValueError):
            shipped(*args)
