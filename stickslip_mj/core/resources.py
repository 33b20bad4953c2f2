"""Where the files shipped with the package live: the robot model, the scenarios, the maps.

One place answers "where is X" for every shipped file, in a source checkout and in an installed
wheel alike.
"""

from __future__ import annotations

import importlib.resources
import os
import pathlib

from stickslip_mj.core.errors import UserError

_ROOT = pathlib.Path(__file__).resolve().parents[1]  # the package folder, stickslip_mj/


def _shipped(folder: str) -> pathlib.Path:
    """The shipped top-level folder ``folder`` (``models`` or ``scenarios``), wherever it is.

    A wheel carries it inside the package (pyproject's ``package-dir`` maps the data package
    ``stickslip_mj.<folder>`` to it); a source checkout and the editable install keep it beside the
    package, at the top of the checkout (the project layout).
    """
    installed = importlib.resources.files("stickslip_mj") / folder
    if installed.is_dir():
        return pathlib.Path(str(installed))
    return _ROOT.parent / folder


MODEL_DIR = _shipped("models") / "miniman3"
SCENARIO_DIR = _shipped("scenarios")
DATA_DIR = _ROOT / "data"

# Names of the shipped scenarios (file stems), accepted wherever a scenario file is.
SCENARIO_NAMES = tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))


def scenario_path(name_or_path: str | os.PathLike[str]) -> pathlib.Path:
    """The scenario file a user named: a path, or the name of a shipped scenario.

    A file that exists wins; otherwise a bare name such as ``paper_sim`` or ``paper_sim.toml``
    names the shipped scenario of that stem (see :data:`SCENARIO_NAMES`).

    Args:
        name_or_path: a path to a scenario TOML file, or a shipped scenario's name.

    Returns:
        The path of the scenario file.

    Raises:
        UserError: if it is neither an existing file nor a shipped name; the message lists the
            shipped names.
    """
    path = pathlib.Path(name_or_path)
    if path.is_file():
        return path
    text = os.fspath(name_or_path)
    stem = text.removesuffix(".toml")
    if path.name == text and stem in SCENARIO_NAMES:
        return SCENARIO_DIR / f"{stem}.toml"
    raise UserError(f"cannot read scenario {text!r}: no such file, nor the name of a shipped "
                    f"scenario ({', '.join(SCENARIO_NAMES)})")
