"""Declarative validation of a data file's header fields and arrays (see :class:`Schema`).

A file type declares what it holds: header fields (:class:`Num`, :class:`Text`, :class:`Exact`,
:class:`Numbers`, nested in :class:`Section` and :class:`Records`), arrays (:class:`Array`: type,
shape with named dimensions shared between arrays and header fields, finiteness, physical range
per column, strict increase for interpolation tables) and consistency checks between fields. The
:class:`Schema` reads a file with :func:`stickslip_mj.core.files.read_npz` and refuses the first bad
field in one line that names it, e.g. ``inverse map m.npz: header field grid.amplitude = -150 is
out of range (0, 150] V``.
"""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import NpzData, read_npz, write_npz
from stickslip_mj.core.schema_fields import (
    Exact,
    Num,
    Numbers,
    Records,
    Section,
    Text,
    _at,
    _Context,
    _Field,
    _out_of_range,
    _show,
)

__all__ = [
    "ENGINE", "FREQUENCY_MAX", "ISO_DATE", "SPEED_MAX", "SPIN_MAX", "TIMESTEP_MAX", "TIME_MAX",
    "VELOCITY_MAX", "VELOCITY_MIN", "VELOCITY_UNITS", "VOLTAGE_MAX", "Array", "Check", "Exact",
    "Num", "Numbers", "Records", "Schema", "Section", "Text", "velocities",
]

# Physical bounds shared by every file type (each file type adds its own).
# Body speed: stick-slip drives this robot at up to ~30 mm/s (the top of the calibrated band);
# even a foot's flyback moves the tip by its ~11 um stroke in >= 0.2 ms (one period of the tube's
# bending mode), about 0.06 m/s. 1 m/s is far above any speed the robot can reach, so a larger
# velocity in a file is corruption, not physics.
SPEED_MAX = 1.0
# Body rotation rate: the same 1 m/s bound at the 10 mm leg radius, 100 rad/s (the robot turns at
# up to ~3.5 rad/s).
SPIN_MAX = 100.0
# A body velocity's bounds and units per component (x, y, theta), for arrays of velocities.
VELOCITY_MAX = (SPEED_MAX, SPEED_MAX, SPIN_MAX)
VELOCITY_MIN = tuple(-v for v in VELOCITY_MAX)
VELOCITY_UNITS = ("m/s", "m/s", "rad/s")
# Any duration or time in a file, s: a day of simulated time is 4e10 steps of 2 us, beyond
# anything this package runs.
TIME_MAX = 86400.0
# Largest timestep a data file may record, s: a file's sanity bound, not the physics' limit. The
# one limit of a run is the preset's (physics.params.validate_preset: 1/20 of the tube tip's
# period, 10 us for the nominal tube); a replay rebuilds the file's preset by name, with its own.
TIMESTEP_MAX = 1e-4
# Largest stepping frequency, Hz: the flyback takes at least one period of the tube's bending mode
# (~0.2 ms) and at most half the sawtooth period, so no drive steps above ~2.4 kHz.
FREQUENCY_MAX = 1e4
# Largest electrode voltage, V: the tube is rated 150 V; piezo tubes of this class take at most a
# few hundred volts.
VOLTAGE_MAX = 1000.0


@dataclass(frozen=True)
class Array:
    """An array entry: real numbers of a shape, finite, in a range, maybe strictly increasing.

    Attributes:
        name: the entry's name.
        shape: sizes per axis: an int, or a dimension name bound by the first array or header
            field (:class:`Num` ``dim``) that gives it; later ones must agree.
        lo, hi: bounds; a tuple applies per column (the last axis).
        unit: printed with the range; a tuple per column.
        increasing: a 1-D array must be strictly increasing (an interpolation table).
        nan_ok: NaN marks "none" here (infinities are still refused).
        required: the entry must be present.
        dtype: the exact dtype the entry must have (``"float64"``, ``"int64"``, ``"bool"``);
            None accepts any real numbers. A ``"bool"`` entry holds flags: no range, kept as
            booleans; the others are returned as float64.
    """

    name: str
    shape: tuple[int | str, ...]
    lo: float | tuple[float, ...] | None = None
    hi: float | tuple[float, ...] | None = None
    unit: str | tuple[str, ...] = ""
    increasing: bool = False
    nan_ok: bool = False
    required: bool = True
    dtype: str | None = None

    def check(self, arrays: Mapping[str, np.ndarray], ctx: _Context
              ) -> tuple[str | None, np.ndarray | None]:
        """(why it is refused or None, the array as float64 or None when absent)."""
        lead = f"array {self.name!r}"
        a = arrays.get(self.name)
        if a is None:
            return (f"{lead} is missing" if self.required else None), None
        if self.dtype is not None and a.dtype != np.dtype(self.dtype):
            return f"{lead} has dtype {a.dtype}; expected {self.dtype}", None
        if self.dtype is None and a.dtype.kind not in "fiu":
            return f"{lead} has dtype {a.dtype}; expected real numbers", None
        why = self._shape(a.shape, ctx)
        if why is not None:
            return why, None
        if a.dtype == np.bool_:
            return None, a
        a = a.astype(np.float64, copy=False)
        bad = np.isinf(a) if self.nan_ok else ~np.isfinite(a)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            return f"{lead} holds {a[idx]} at {list(idx)}; expected finite numbers", None
        if self.lo is not None or self.hi is not None:
            ncol = a.shape[-1] if a.ndim else 1
            lo = np.array([-np.inf if _at(self.lo, j) is None else _at(self.lo, j)
                           for j in range(ncol)])
            hi = np.array([np.inf if _at(self.hi, j) is None else _at(self.hi, j)
                           for j in range(ncol)])
            out = (a < lo) | (a > hi)
            if out.any():
                idx = tuple(int(i) for i in np.argwhere(out)[0])
                j = idx[-1] if idx else 0
                why = _out_of_range(_at(self.lo, j), _at(self.hi, j), False, False,
                                    _at(self.unit, j))
                return f"{lead} value {_show(float(a[idx]))} at {list(idx)} {why}", None
        if self.increasing and a.ndim == 1 and a.size > 1:
            step = np.diff(a)
            if not np.all(step > 0):
                i = int(np.flatnonzero(~(step > 0))[0])
                return (f"{lead} is not strictly increasing: [{i + 1}] = {a[i + 1]:.6g} after "
                        f"[{i}] = {a[i]:.6g}"), None
        return None, a

    def _shape(self, shape: tuple[int, ...], ctx: _Context) -> str | None:
        want = ", ".join(str(d) for d in self.shape) + ("," if len(self.shape) == 1 else "")
        lead = f"array {self.name!r} has shape {shape}; expected ({want})"
        if len(shape) != len(self.shape):
            return lead
        for size, d in zip(shape, self.shape, strict=True):
            if isinstance(d, int):
                if size != d:
                    return lead
            elif d in ctx.dims:
                bound, source = ctx.dims[d]
                if size != bound:
                    return f"{lead} with {d} = {bound} (from {source})"
            else:
                why = ctx.bind(d, size, f"array {self.name!r}")
                if why is not None:
                    return why
        return None


Check = Callable[[dict, dict[str, np.ndarray]], "str | None"]

# The engine a file was made on (stickslip_mj.core.engine.versions), which write_npz stamps into
# every header and the maps keep in their provenance; files written before 0.2.1 have none (they
# load,
# a map with a one-line warning: stickslip_mj.core.engine).
_VERSION = dict(pattern=r"[0-9][0-9A-Za-z.+!_-]*", describe="a version number")
ENGINE = Section(engine.FIELD, tuple(Text(k, **_VERSION) for k in ("mujoco", "numpy", "scipy")),
                 required=False)


def velocities(name: str, shape: tuple[int | str, ...], *, signed: bool = True,
               **options: Any) -> Array:
    """An array of body velocities (last axis x, y, theta) within the physical bounds.

    Args:
        name: the entry's name.
        shape: its shape, the last axis of size 3.
        signed: velocities of either sign, within +-:data:`VELOCITY_MAX`; False for magnitudes
            (a spread, a limit), from 0.
        options: the other fields of :class:`Array` (``dtype``, ``required``, ...).

    Returns:
        The entry, in m/s, m/s, rad/s.
    """
    return Array(name, shape, VELOCITY_MIN if signed else 0, VELOCITY_MAX, VELOCITY_UNITS,
                 **options)


@dataclass(frozen=True)
class Schema:
    """Everything a file type holds, checked field by field; the first refusal is raised.

    Attributes:
        what: the file type in messages, e.g. ``"inverse map"``.
        format: the header's ``format``.
        version: the header's ``version``.
        fields: the header fields (:class:`Num`, :class:`Text`, :class:`Section`, ...).
        arrays: the array entries; any other entry is refused.
        minimum: least size of each named array dimension.
        checks: consistency between fields, run once every field has passed: each takes the
            header and the (float64) arrays and returns why they disagree, naming the fields,
            or None.
    """

    what: str
    format: str
    version: int
    fields: tuple[_Field, ...] = ()
    arrays: tuple[Array, ...] = ()
    minimum: Mapping[str, int] = field(default_factory=dict)
    checks: tuple[Check, ...] = ()

    def validate(self, data: NpzData) -> NpzData:
        """Check every field of ``data``.

        Args:
            data: what :func:`read_npz` read.

        Returns:
            The same header, with every declared array as float64.

        Raises:
            UserError: ``"<what> <path>: <the field and what is wrong>"``.
        """
        ctx = _Context(self.minimum)

        def refuse(why: str) -> UserError:
            return UserError(f"{self.what} {data.path}: {why}")

        for f in (ENGINE, *self.fields):
            why = f.check(data.header, "", ctx)
            if why is not None:
                raise refuse(why)
        known = {a.name for a in self.arrays}
        extra = sorted(set(data.arrays) - known)
        if extra:
            raise refuse(f"unexpected array {extra[0]!r}; a {self.what} holds "
                         f"{', '.join(sorted(known))}")
        arrays = {}
        for spec in self.arrays:
            why, a = spec.check(data.arrays, ctx)
            if why is not None:
                raise refuse(why)
            if a is not None:
                arrays[spec.name] = a
        for check in self.checks:
            why = check(data.header, arrays)
            if why is not None:
                raise refuse(why)
        return NpzData(data.path, data.header, arrays)

    def write(self, path: str | os.PathLike, header: Mapping[str, Any],
              arrays: Mapping[str, np.ndarray]) -> pathlib.Path:
        """Check ``header`` and ``arrays`` as :meth:`read` would, then :func:`write_npz` them.

        A file this project writes is one it reads back: a value :meth:`validate` would refuse
        is refused before anything is written.

        Raises:
            UserError: as :meth:`validate`, naming the field.
        """
        head = json.loads(json.dumps(dict(header, format=self.format, version=self.version)))
        self.validate(NpzData(pathlib.Path(path), head, {k: np.asarray(v)
                                                         for k, v in arrays.items()}))
        return write_npz(path, self.format, self.version, header, arrays)

    def read(self, path: str | os.PathLike, *, hint: str | None = None) -> NpzData:
        """:func:`read_npz` of this file type, then :meth:`validate`.

        Args:
            path: the ``.npz`` file.
            hint: how to make the file (see :func:`read_npz`).

        Returns:
            The validated header and arrays.

        Raises:
            UserError: as :func:`read_npz` and :meth:`validate`.
        """
        return self.validate(read_npz(path, what=self.what, format=self.format,
                                      version=self.version, hint=hint))


# An ISO 8601 date and time, as datetime.isoformat writes it.
ISO_DATE = dict(pattern=r"\d{4}-\d\d-\d\dT\d\d:\d\d(:\d\d(\.\d+)?)?([+-]\d\d:\d\d|Z)?",
                describe="an ISO 8601 date and time")
