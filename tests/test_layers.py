"""The package's layers: every module imports only from its own layer or the ones below.

Data flows one way (README, "Architecture"): the base (errors, files, schema, ...) knows no model;
the physics knows no maps; the maps know no closed loop; the applications sit on top. The rule
is read from the source (every ``import`` and ``from ... import``, also under TYPE_CHECKING), so
a new upward import fails here before it becomes an import loop.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "stickslip_mj"

# Layer of each top-level module or sub-package of stickslip_mj, lowest first.
LAYERS = {
    "core": 0,
    "physics": 1,
    "maps": 2, "validation": 2,
    "render": 3, "figures": 3,
    "closed_loop": 4,
    "apps": 5,
    "cli": 6, "__init__": 6,
}


def _unit(module: str) -> str | None:
    """``stickslip_mj.maps.calibration`` -> ``maps``; ``stickslip_mj`` -> None (see _imports)."""
    parts = module.split(".")
    return parts[1] if parts[0] == "stickslip_mj" and len(parts) > 1 else None


def _imports(path: pathlib.Path) -> set[str]:
    """The stickslip_mj units a source file imports (``from stickslip_mj import x`` is unit x)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {u for a in node.names if (u := _unit(a.name))}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "stickslip_mj":
                out |= {a.name for a in node.names}
            elif (u := _unit(node.module)):
                out.add(u)
    return out


def _own_unit(path: pathlib.Path) -> str:
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_unit_has_a_layer():
    units = {_own_unit(p) for p in SOURCES}
    assert units <= set(LAYERS), f"give these a layer: {sorted(units - set(LAYERS))}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_layer_above_its_own(path):
    own = _own_unit(path)
    above = sorted(u for u in _imports(path) - {own} if LAYERS.get(u, 99) > LAYERS[own])
    assert not above, f"{path.relative_to(ROOT)} (layer {LAYERS[own]}) imports {above}"


def test_controllers_import_neither_mujoco_nor_the_package():
    for path in sorted((ROOT / "controllers").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            bad = [n for n in names if n.split(".")[0] in {"mujoco", "stickslip_mj"}]
            assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_controllers_alone_load_every_shipped_scenario(tmp_path):
    # In a fresh interpreter where importing mujoco or stickslip_mj fails: the controllers
    # package reads its own tables of every shipped scenario and passes over the physics' ones.
    script = tmp_path / "alone.py"
    script.write_text(
        "import importlib.abc, pathlib, sys\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('mujoco', 'stickslip_mj'):\n"
        "            raise ImportError(f'{name} is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "from controllers.scenario import load_scenario\n"
        "for f in sorted(pathlib.Path(sys.argv[1]).glob('*.toml')):\n"
        "    s = load_scenario(f)\n"
        "    print(f.name, type(s).__name__)\n"
        "assert 'mujoco' not in sys.modules and 'stickslip_mj' not in sys.modules\n")
    out = subprocess.run([sys.executable, str(script), str(ROOT / "scenarios")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    shipped = sorted(p.name for p in (ROOT / "scenarios").glob("*.toml"))
    assert [line.split()[0] for line in out.stdout.splitlines()] == shipped
