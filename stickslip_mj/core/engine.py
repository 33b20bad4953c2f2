"""The engine a result was computed on: versions recorded in every data file, checked on load.

The MuJoCo release is part of the physics: 4.0.1 and 4.1.0 step the same robot 1-2% apart and
answer one of the Fig. 2 claims with opposite signs (docs/engine.md, benchmarks/engine_drift.py).
So every data file records :func:`versions` (:func:`stickslip_mj.core.files.write_npz` stamps it),
and a map made on another MuJoCo version is used with one line of warning
(:class:`~stickslip_mj.core.errors.EngineMismatchWarning`) that names the command to regenerate it.
numpy and scipy are recorded (the fits and the reference use them) but not checked: no result
measured here moved with them.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
import scipy

from stickslip_mj.core.errors import EngineMismatchWarning

FIELD = "engine"  # the header field that holds versions()


def versions() -> dict[str, str]:
    """The versions of the packages a result depends on: mujoco, numpy, scipy."""
    return {"mujoco": mujoco.__version__, "numpy": np.__version__, "scipy": scipy.__version__}


def mismatch(recorded: Any, *, what: str, path: str | os.PathLike, fix: str) -> str | None:
    """Why a file's recorded engine is not the running one, in one line, or None.

    Args:
        recorded: the file's ``engine`` header field (absent in files written before 0.2.1).
        what: the file type in messages, e.g. ``"inverse map"``.
        path: the file.
        fix: how to remake it, e.g. ``"regenerate it with `stickslip calibrate ...`"``.
    """
    now = mujoco.__version__
    made = recorded.get("mujoco") if isinstance(recorded, Mapping) else None
    if made == now:
        return None
    where = ("records no MuJoCo version" if made is None
             else f"was made on mujoco {made}")
    return (f"{what} {path} {where}, this is mujoco {now}: its numbers are another engine's "
            f"(1-2% on a step, docs/engine.md); {fix}")


def warn_if_foreign(recorded: Any, *, what: str, path: str | os.PathLike, fix: str) -> None:
    """Warn once (:class:`EngineMismatchWarning`) when :func:`mismatch` finds a difference."""
    why = mismatch(recorded, what=what, path=path, fix=fix)
    if why is not None:
        warnings.warn(EngineMismatchWarning(why), stacklevel=3)
