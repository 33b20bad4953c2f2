"""Where a map was made: the provenance a measurement records, and the check on loading it.

A map (inverse map, error map, whole-space map) records :func:`made_on` its model; loading checks
it with :func:`check_provenance` against the model in use, refusing another preset, seed, model
files or numerical settings, and warning once for another MuJoCo version.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.params import NUMERICS_BEFORE_RECORDED

if TYPE_CHECKING:
    from stickslip_mj.physics.model import BuiltModel


def made_on(built: BuiltModel) -> dict[str, Any]:
    """The provenance a measurement on ``built`` records: what :func:`check_provenance` checks.

    Returns:
        ``preset``, ``seed``, ``model_hash``, ``numerics`` (the preset's numerical settings) and
        ``engine`` (:func:`stickslip_mj.core.engine.versions`), JSON-serialisable.
    """
    p = built.preset
    return dict(preset=p.name, seed=p.seed, model_hash=built.model_hash,
                numerics=dataclasses.asdict(p.numerics), **{engine.FIELD: engine.versions()})


def check_provenance(provenance: Mapping[str, Any], built: BuiltModel, *, what: str,
                     path: str | os.PathLike, made: str, fix: str) -> None:
    """Refuse a map that was not made on ``built``: preset and seed, model files, numerics.

    The numerical settings are compared where the file records them (error maps written before
    they did carry none; they were measured on their preset's defaults). A map made on another
    MuJoCo version (or recording none) is accepted with one
    :class:`~stickslip_mj.core.errors.EngineMismatchWarning` naming ``fix``: the step differs by
    1-2%
    between releases, inside what the loop corrects, but its numbers are not this engine's.

    Args:
        provenance: the map's recorded provenance (:func:`made_on`: ``preset``, ``seed``,
            ``model_hash``, ``numerics``, ``engine``).
        built: the model in use.
        what: the file type in messages, e.g. ``"inverse map"``.
        path: the file.
        made: the verb for how it was made, e.g. ``"calibrated"``.
        fix: how to remake it, e.g. ``"regenerate it with `stickslip calibrate ...`"``.

    Raises:
        UserError: one line naming what differs, and the fix.
    """
    p = built.preset
    if provenance.get("preset") != p.name or provenance.get("seed") != p.seed:
        raise UserError(f"{what} {path} was {made} for preset {provenance.get('preset')!r} "
                        f"(seed {provenance.get('seed')!r}), not {p.name!r} (seed {p.seed!r}); "
                        f"use that preset's map or {fix}")
    if provenance.get("model_hash") != built.model_hash:
        raise UserError(f"{what} {path} was {made} on model files "
                        f"{str(provenance.get('model_hash'))[:12]}, these are "
                        f"{built.model_hash[:12]}; {fix}")
    # A field the record predates was at its value of the time (params.NUMERICS_BEFORE_RECORDED).
    if "numerics" in provenance and {**NUMERICS_BEFORE_RECORDED, **provenance["numerics"]
                                     } != dataclasses.asdict(p.numerics):
        raise UserError(f"{what} {path} was {made} with other numerical settings "
                        f"({provenance['numerics']!r}); {fix}")
    engine.warn_if_foreign(provenance.get(engine.FIELD), what=what, path=path, fix=fix)
