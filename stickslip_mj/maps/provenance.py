"""Where a map was made: the provenance a measurement records, its fields, and the check on loading.

A map (inverse map, error map, whole-space map) records :func:`made_on` its model; its file
declares those fields (:data:`NUMERICS`, :func:`made_on_section`), and loading checks them with
:func:`check_provenance` against the model in use, refusing another preset, seed, model files or
numerical settings, and warning once for another MuJoCo version.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.schema import ENGINE, TIMESTEP_MAX, Num, Section, Text, _Field
from stickslip_mj.physics.params import INTEGRATORS, NUMERICS_BEFORE_RECORDED, SOLVERS

if TYPE_CHECKING:
    from stickslip_mj.physics.model import BuiltModel

# The numerical settings as a map records them (physics.params.Numerics; the ranges of
# physics.params.validate_preset).
NUMERICS = Section("numerics", (
    Num("timestep", 0, TIMESTEP_MAX, "s", lo_open=True),
    Num("contact_impedance", 0, 1, lo_open=True, hi_open=True),
    Num("impratio", 0, None, lo_open=True),
    Num("noslip_iterations", 0, None, integer=True),
    Num("tolerance", 0, None),
    Num("iterations", 1, None, integer=True),
    Text("integrator", choices=INTEGRATORS),
    # Maps made before the solver was recorded lack it (params.NUMERICS_BEFORE_RECORDED).
    Text("solver", choices=SOLVERS, required=False),
))

def made_on(built: BuiltModel) -> dict[str, Any]:
    """The provenance a measurement on ``built`` records: what :func:`check_provenance` checks.

    Returns:
        ``preset``, ``seed``, ``model_hash``, ``numerics`` (the preset's numerical settings) and
        ``engine`` (:func:`stickslip_mj.core.engine.versions`), JSON-serialisable.
    """
    p = built.preset
    return dict(preset=p.name, seed=p.seed, model_hash=built.model_hash,
                numerics=dataclasses.asdict(p.numerics), **{engine.FIELD: engine.versions()})


def made_on_section(*fields: _Field) -> Section:
    """The ``provenance`` header section of a measured map: :func:`made_on`'s record and ``fields``.

    The engine, preset and model hash are required; the seed (null for a preset without one)
    and the numerical settings are optional: synthetic maps (tests) and maps written before the
    numerics were recorded lack them.

    Args:
        fields: the map type's own provenance fields, checked after the seed.

    Returns:
        The section, for the map type's :class:`~stickslip_mj.core.schema.Schema`.
    """
    return Section("provenance", (
        ENGINE,
        Text("preset"),
        Text("model_hash"),
        Num("seed", integer=True, required=False, nullable=True),
        *fields,
        dataclasses.replace(NUMERICS, required=False),
    ))


def check_provenance(provenance: Mapping[str, Any], built: BuiltModel, *, what: str,
                     path: str | os.PathLike, made: str, fix: str) -> None:
    """Refuse a map that was not made on ``built``: preset and seed, model files, numerics.

    The numerical settings are compared where the file records them (error maps written before
    they did carry none; they were measured on their preset's defaults). A map made on another
    MuJoCo version (or recording none) is accepted with one
    :class:`~stickslip_mj.core.errors.EngineMismatchWarning` naming ``fix``: the step differs by
    1-2% between releases, inside what the loop corrects, but its numbers are not this engine's.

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
