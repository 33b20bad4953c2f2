"""Packaging: a wheel of this checkout carries the model, the scenarios and the maps, and runs.

The wheel is built offline (``pip wheel --no-build-isolation``, with the setuptools of the dev
extras) from a copy of the checkout, installed with ``--no-deps --no-index`` into a fresh venv
that sees this environment's third-party packages through a ``.pth`` file (a ``.pth`` line only
adds a folder to ``sys.path``: the ``.pth`` files inside that folder, among them the editable
install's finder, are not run), and run from a folder outside the checkout.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resources import MODEL_DIR, SCENARIO_DIR, SCENARIO_NAMES, scenario_path
from stickslip_mj.physics.model import files_hash

ROOT = Path(__file__).resolve().parents[1]
# What the build reads: the top-level files (pyproject.toml, README.md, ...) and these folders.
SOURCES = ("stickslip_mj", "controllers", "models", "scenarios")
JUNK = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
SETUPTOOLS_MIN = 77  # pyproject's build-system requires; the SPDX `license` string needs it

# Run inside the fresh venv: where everything came from, and the shipped map checked against the
# model files it finds there (InverseMap.load raises UserError on a model-hash mismatch).
PROBE = """
import json, stickslip_mj
from stickslip_mj.core import resources
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.model import build_model, files_hash
built = build_model("nominal")
InverseMap.for_model(built)
print(json.dumps({"package": stickslip_mj.__file__, "model_dir": str(resources.MODEL_DIR),
                  "scenario_dir": str(resources.SCENARIO_DIR),
                  "scenarios": list(resources.SCENARIO_NAMES), "hash": files_hash(),
                  "built_hash": built.model_hash}))
"""


def _build_skip_reason() -> str | None:
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return "setuptools is not installed (pip install -e '.[dev]' brings it)"
    if int(version.split(".")[0]) < SETUPTOOLS_MIN:
        return f"setuptools {version} is older than the build needs (>= {SETUPTOOLS_MIN})"
    try:
        import pip  # noqa: F401
    except ImportError:
        return "pip is not installed"
    return None


def _run(cmd: list, cwd: Path, env: dict) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, f"{cmd} exited {res.returncode}:\n{res.stdout}\n{res.stderr}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the wheel of this checkout: (venv, wheel, work dir, env, its purelib)."""
    reason = _build_skip_reason()
    if reason:
        pytest.skip(f"cannot build the wheel offline: {reason}")
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"
    src.mkdir()
    for p in ROOT.iterdir():
        if p.is_file():
            shutil.copy2(p, src / p.name)
    for name in SOURCES:
        shutil.copytree(ROOT / name, src / name, ignore=JUNK)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PIP_NO_INDEX"] = "1"  # offline: nothing may be downloaded
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", base / "dist", src], base, env)
    (wheel,) = (base / "dist").glob("stickslip_mj-*.whl")

    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], base, env)
    fresh = Path(_run([venv / "bin" / "python", "-c",
                       "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                      base, env).stdout.strip())
    ours = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (fresh / "_stickslip_test_deps.pth").write_text("".join(f"{p}\n" for p in ours))
    # --ignore-installed: pip sees this environment's stickslip_mj through the .pth and must
    # neither uninstall it nor skip the wheel because of it.
    _run([venv / "bin" / "python", "-m", "pip", "install", "--no-deps", "--no-index",
          "--ignore-installed", "-q", wheel], base, env)
    work = base / "work"
    work.mkdir()
    return venv, wheel, work, env, fresh


def test_wheel_carries_the_model_scenarios_and_maps(installed):
    _, wheel, *_ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    model = {f"stickslip_mj/models/miniman3/{p.relative_to(MODEL_DIR).as_posix()}"
             for p in [*MODEL_DIR.glob("*.xml"), *MODEL_DIR.glob("*.md"),
                       *(MODEL_DIR / "assets").glob("*")]}
    scenarios = {f"stickslip_mj/scenarios/{n}.toml" for n in SCENARIO_NAMES}
    maps = {f"stickslip_mj/data/{p.name}" for p in (ROOT / "stickslip_mj" / "data").glob("*.npz")}
    assert maps and {"stickslip_mj/models/miniman3/scene.xml"} <= model
    assert model | scenarios | maps <= names


def test_installed_package_finds_its_files_and_the_same_model_hash(installed):
    venv, _, work, env, fresh = installed
    got = json.loads(_run([venv / "bin" / "python", "-c", PROBE], work, env).stdout)
    assert Path(got["package"]).is_relative_to(fresh)
    assert Path(got["model_dir"]) == fresh / "stickslip_mj" / "models" / "miniman3"
    assert Path(got["scenario_dir"]) == fresh / "stickslip_mj" / "scenarios"
    assert got["scenarios"] == list(SCENARIO_NAMES)
    # The shipped maps record the hash of the checkout's model files; the wheel's must match.
    assert got["hash"] == got["built_hash"] == files_hash()


# make test-all: a fresh venv and the CLI in it, ~20 s; the wheel's contents and hash stay in make
# test
@pytest.mark.slow
def test_installed_cli_runs_outside_the_checkout(installed):
    venv, _, work, env, _ = installed
    stickslip = venv / "bin" / "stickslip"
    drive = _run([stickslip, "drive", "--axis", "x", "--frequency", "800", "--amplitude", "150",
                  "--soft-start", "0.005", "--settle", "0", "--duration", "0.005", "--json"],
                 work, env)
    assert len(json.loads(drive.stdout)["velocity_body"]) == 3
    nav = _run([stickslip, "navigate", "--model", "kinematic", "--scenario", "paper_sim",
                "--out", work / "nav", "--json"], work, env)
    assert "final_distance_m" in json.loads(nav.stdout)


def test_checkout_resources_point_at_the_top_level_folders():
    # This session runs from the checkout (editable install or PYTHONPATH): models/ and
    # scenarios/ are found where the project layout keeps them.
    assert MODEL_DIR == ROOT / "models" / "miniman3"
    assert SCENARIO_DIR == ROOT / "scenarios"
    assert {"paper_sim", "short"} <= set(SCENARIO_NAMES)


def test_scenario_path_takes_a_file_or_a_shipped_name(tmp_path, monkeypatch):
    shipped = SCENARIO_DIR / "paper_sim.toml"
    assert scenario_path("paper_sim") == shipped
    assert scenario_path("paper_sim.toml") == shipped
    own = tmp_path / "paper_sim.toml"
    own.write_text("")
    assert scenario_path(own) == own  # an existing file wins over the shipped name
    monkeypatch.chdir(tmp_path)
    assert scenario_path("paper_sim.toml") == Path("paper_sim.toml")
    (tmp_path / "short").mkdir()  # a folder of that name is not a scenario file
    assert scenario_path("short") == SCENARIO_DIR / "short.toml"


@pytest.mark.parametrize("bad", ["nope", "scenarios/paper_sim.toml", "paper_sim.yaml", ""])
def test_unknown_scenario_is_one_line_listing_the_shipped_names(bad, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError) as exc:
        scenario_path(bad)
    msg = str(exc.value)
    assert "\n" not in msg and repr(bad) in msg and ", ".join(SCENARIO_NAMES) in msg
