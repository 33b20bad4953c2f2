"""Where the files shipped with the package live: the robot model, the scenarios, the maps.

One place answers "where is X" for every shipped file, in a source checkout and in an installed
wheel alike.
"""

from __future__ import annotations

import pathlib

_ROOT = pathlib.Path(__file__).resolve().parent

# Source checkout: models/ and scenarios/ sit beside the package (the project layout).
MODEL_DIR = _ROOT.parent / "models" / "miniman3"
SCENARIO_DIR = _ROOT.parent / "scenarios"
DATA_DIR = _ROOT / "data"
