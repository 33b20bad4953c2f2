"""The engine is part of the physics: the lock pins it, every data file records it, a map made on
another engine warns in one line (stickslip_mj.core.engine, docs/engine.md)."""

from __future__ import annotations

import json
import pathlib
import re
import tomllib
import warnings

import mujoco
import numpy as np
import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from stickslip_mj import cli
from stickslip_mj.core import engine
from stickslip_mj.core.errors import EngineMismatchWarning
from stickslip_mj.core.files import read_npz, write_npz
from stickslip_mj.core.resources import DATA_DIR
from stickslip_mj.maps.calibration import InverseMap

ROOT = pathlib.Path(__file__).resolve().parents[2]
LOCK = ROOT / "requirements.lock"


def _lock() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([A-Za-z0-9_.+\-]+)", line.strip())
            assert m, f"requirements.lock line {line!r} is not name==version"
            pins[canonicalize_name(m[1])] = m[2]
    return pins


def test_the_lock_pins_every_dependency_the_project_declares():
    pins = _lock()
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        declared += extra
    for text in declared:
        req = Requirement(text)
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is declared in pyproject.toml but not locked"
        # The wheel's range admits what the project's own installs use.
        assert req.specifier.contains(pins[name], prereleases=True), (text, pins[name])
    for tool in ("pip", "setuptools"):  # the installer and the editable build are pinned too
        assert tool in pins


def test_the_running_engine_is_the_locked_one():
    # The suite's physics tolerances and the shipped maps were measured on the locked engine; on
    # another one the step moves 1-2% and a Fig. 2 claim flips (docs/engine.md), so say so here
    # first instead of letting those tests fail obscurely. `make test` installs from the lock.
    assert mujoco.__version__ == _lock()["mujoco"], (
        f"mujoco {mujoco.__version__} is installed, requirements.lock pins "
        f"{_lock()['mujoco']}: run `make clean test`")


def test_every_shipped_data_file_names_the_locked_engine():
    files = sorted(DATA_DIR.glob("*.npz"))
    assert len(files) == 8
    for path in files:
        with np.load(path) as z:
            header = json.loads(str(z["header"]))
        prov = header.get("provenance", header)  # maps keep it in their provenance
        assert prov[engine.FIELD]["mujoco"] == _lock()["mujoco"], path.name
        assert header[engine.FIELD] == prov[engine.FIELD], path.name
        assert set(prov[engine.FIELD]) == {"mujoco", "numpy", "scipy"}


def test_every_written_file_records_the_engine_and_a_rewrite_keeps_the_original(tmp_path):
    path = write_npz(tmp_path / "a.npz", "t.x", 1, {}, {"v": np.zeros(2)})
    assert read_npz(path, what="x", format="t.x", version=1).header["engine"] == engine.versions()
    old = {"mujoco": "3.0.0", "numpy": "1.26.0", "scipy": "1.11.0"}
    path = write_npz(tmp_path / "b.npz", "t.x", 1, {"engine": old}, {"v": np.zeros(2)})
    assert read_npz(path, what="x", format="t.x", version=1).header["engine"] == old


def _foreign_map(tmp_path: pathlib.Path, recorded) -> pathlib.Path:
    """The shipped nominal map with its engine record replaced (None: removed, as in files
    written before 0.2.1; write_npz would stamp one, so the file is written raw)."""
    path = tmp_path / "map.npz"
    with np.load(DATA_DIR / "map_nominal.npz") as z:
        entries = {k: z[k] for k in z.files}
    header = json.loads(str(entries["header"]))
    header.pop(engine.FIELD)
    if recorded is not None:
        header[engine.FIELD] = recorded
    entries["header"] = np.array(json.dumps(header))
    np.savez(path, **entries)
    return path


def test_a_map_made_on_another_engine_warns_once_naming_the_fix(tmp_path, nominal):
    path = _foreign_map(tmp_path, dict(engine.versions(), mujoco="3.0.0"))
    with pytest.warns(EngineMismatchWarning) as record:
        inv = InverseMap.load(path, nominal)
    (w,) = record
    text = str(w.message)
    assert "\n" not in text
    assert f"made on mujoco 3.0.0, this is mujoco {mujoco.__version__}" in text
    assert f"stickslip calibrate --preset nominal --out {path}" in text
    # The map is still used: its numbers are another engine's, its contents are valid.
    shipped = InverseMap.for_model(nominal).calibration.velocity
    assert np.array_equal(inv.calibration.velocity, shipped)


def test_a_map_recording_no_engine_warns(tmp_path, nominal):
    path = _foreign_map(tmp_path, None)
    with pytest.warns(EngineMismatchWarning, match="records no MuJoCo version"):
        InverseMap.load(path, nominal)


def test_a_map_made_on_this_engine_is_silent(tmp_path, nominal):
    path = _foreign_map(tmp_path, engine.versions())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        InverseMap.load(path, nominal)
    # numpy and scipy are recorded, not checked: only the engine moved a measured result.
    path = _foreign_map(tmp_path, dict(engine.versions(), numpy="1.0"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        InverseMap.load(path, nominal)


def test_the_cli_prints_an_engine_warning_as_one_line(capsys):
    with cli._one_line_warnings("stickslip x"):
        warnings.warn(EngineMismatchWarning("map m.npz was made\non mujoco 3.0.0"), stacklevel=1)
    err = capsys.readouterr().err
    assert err == "stickslip x: warning: map m.npz was made on mujoco 3.0.0\n"
