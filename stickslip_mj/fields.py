"""Declarative validation of a data file's header fields and arrays (see :class:`Schema`).

A file type declares what it holds: header fields (:class:`Num`, :class:`Text`, :class:`Exact`,
:class:`Numbers`, nested in :class:`Section` and :class:`Records`), arrays (:class:`Array`: type,
shape with named dimensions shared between arrays and header fields, finiteness, physical range
per column, strict increase for interpolation tables) and consistency checks between fields. The
:class:`Schema` reads a file with :func:`stickslip_mj.files.read_npz` and refuses the first bad
field in one line that names it, e.g. ``inverse map m.npz: header field grid.amplitude = -150 is
out of range (0, 150] V``.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stickslip_mj import engine
from stickslip_mj.errors import UserError
from stickslip_mj.files import NpzData, read_npz, write_npz

# Physical bounds shared by every file type (each file type adds its own).
# Body speed: stick-slip drives this robot at up to ~30 mm/s (the top of the calibrated band);
# even a foot's flyback moves the tip by its ~11 um stroke in >= 0.2 ms (one period of the tube's
# bending mode), about 0.06 m/s. 1 m/s is far above any speed the robot can reach, so a larger
# velocity in a file is corruption, not physics.
SPEED_MAX = 1.0
# Body rotation rate: the same 1 m/s bound at the 10 mm leg radius, 100 rad/s (the robot turns at
# up to ~3.5 rad/s).
SPIN_MAX = 100.0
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


@dataclass
class _Context:
    """Array dimensions bound so far: name -> (size, where it was bound), and their minima."""

    minimum: Mapping[str, int]
    dims: dict[str, tuple[int, str]] = field(default_factory=dict)

    def bind(self, dim: str, size: int, source: str) -> str | None:
        low = self.minimum.get(dim, 0)
        if size < low:
            return f"{source} gives {dim} = {size}; at least {low} needed"
        self.dims[dim] = (size, source)
        return None


def _show(value: Any) -> str:
    """A value as messages print it (numbers with 6 significant digits, others by repr)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _interval(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool,
              unit: str) -> str:
    """The accepted range as text: "(0, 150] V", ">= 0 s", "any"."""
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return "any finite value"


def _out_of_range(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool,
                  unit: str) -> str:
    """The refusal: 'is out of range (0, 150] V', or one-sided 'is out of range (give >= 0 s)'."""
    rng = _interval(lo, hi, lo_open, hi_open, unit)
    if lo is not None and hi is not None:
        return f"is out of range {rng}"
    return f"is out of range (give {rng})"


def _outside(v: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    return ((lo is not None and (v <= lo if lo_open else v < lo))
            or (hi is not None and (v >= hi if hi_open else v > hi)))


def _at(seq: float | Sequence[float] | None, i: int) -> Any:
    """Per-column bound or unit: a sequence is indexed by the last axis, a scalar applies to all."""
    return seq[i] if isinstance(seq, (tuple, list)) else seq


def _number_problem(value: Any, *, integer: bool, lo: float | None, hi: float | None,
                    lo_open: bool, hi_open: bool, unit: str) -> str | None:
    """Why ``value`` is not an accepted number, or None."""
    accepted = "an integer" if integer else "a number"
    if lo is not None or hi is not None:
        rng = _interval(lo, hi, lo_open, hi_open, unit)
        accepted += f" in {rng}" if lo is not None and hi is not None else f" {rng}"
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        return f"is not {'an integer' if integer else 'a number'}; give {accepted}"
    try:
        finite = math.isfinite(value)
    except OverflowError:  # a JSON integer beyond the float range
        finite = False
    if not finite:
        return f"is not finite; give {accepted}"
    if _outside(value, lo, hi, lo_open, hi_open):
        return _out_of_range(lo, hi, lo_open, hi_open, unit)
    return None


class _Field:
    """A header field: looked up in its JSON object, then checked by ``_problem``."""

    key: str
    required: bool
    nullable: bool

    def check(self, obj: Mapping, prefix: str, ctx: _Context) -> str | None:
        name = prefix + self.key
        if self.key not in obj:
            return f"header field {name} is missing" if self.required else None
        value = obj[self.key]
        if value is None:
            return None if self.nullable else f"header field {name} is null"
        return self._problem(value, name, ctx)

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        raise NotImplementedError


@dataclass(frozen=True)
class Num(_Field):
    """A number: integer or real, finite, in a range, optionally one of ``choices``.

    Attributes:
        key: the field's name in its JSON object.
        lo, hi: bounds (None: unbounded); ``lo_open``/``hi_open`` exclude them.
        unit: printed after the range.
        integer: only integers (not 5.0, not true).
        choices: the accepted values, if only a few are.
        dim: binds this array dimension to the value (shapes are then checked against it).
        required: the field must be present; nullable: it may be null.
    """

    key: str
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    choices: tuple[float, ...] | None = None
    dim: str | None = None
    required: bool = True
    nullable: bool = False

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        why = _number_problem(value, integer=self.integer, lo=self.lo, hi=self.hi,
                              lo_open=self.lo_open, hi_open=self.hi_open, unit=self.unit)
        if self.choices is not None and (why is not None or value not in self.choices):
            why = f"is not one of {', '.join(map(_show, self.choices))}"
        if why is not None:
            return f"header field {name} = {_show(value)} {why}"
        if self.dim is not None:
            return ctx.bind(self.dim, int(value), f"header field {name}")
        return None


@dataclass(frozen=True)
class Text(_Field):
    """A non-empty string, optionally one of ``choices`` or matching ``pattern``.

    Attributes:
        key: the field's name.
        choices: the accepted strings.
        pattern: a regular expression the whole string must match, described by ``describe``.
        required, nullable: as for :class:`Num`.
    """

    key: str
    choices: tuple[str, ...] | None = None
    pattern: str | None = None
    describe: str = ""
    required: bool = True
    nullable: bool = False

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        lead = f"header field {name} = {_show(value)}"
        if not isinstance(value, str) or not value:
            return f"{lead} is not a non-empty string"
        if self.choices is not None and value not in self.choices:
            return f"{lead} is not one of {', '.join(map(repr, self.choices))}"
        if self.pattern is not None and not re.fullmatch(self.pattern, value):
            return f"{lead} is not {self.describe or 'of the form ' + self.pattern}"
        return None


@dataclass(frozen=True)
class Exact(_Field):
    """A field that must hold exactly ``value`` (e.g. the order of the axes)."""

    key: str
    value: Any
    required: bool = True
    nullable: bool = False

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        if value != self.value or type(value) is not type(self.value):
            return f"header field {name} = {_show(value)} is not {self.value!r}"
        return None


@dataclass(frozen=True)
class Numbers(_Field):
    """A nested list of numbers (or of booleans) of a fixed shape.

    Attributes:
        key: the field's name.
        shape: lengths per nesting level, e.g. ``(3, 3)``.
        lo, hi, unit: bounds and units; a tuple applies per position along the last level.
        lo_open, hi_open: exclude the bounds.
        nullable_items: items may be null (a NaN written as JSON null).
        flags: items are booleans instead of numbers.
        required, nullable: as for :class:`Num`.
    """

    key: str
    shape: tuple[int, ...]
    lo: float | tuple[float, ...] | None = None
    hi: float | tuple[float, ...] | None = None
    unit: str | tuple[str, ...] = ""
    lo_open: bool = False
    hi_open: bool = False
    nullable_items: bool = False
    flags: bool = False
    required: bool = True
    nullable: bool = False

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        return self._walk(value, name, 0, -1)

    def _walk(self, value: Any, name: str, depth: int, index: int) -> str | None:
        lead = f"header field {name} = {_show(value)}"
        if depth < len(self.shape):
            n = self.shape[depth]
            if not isinstance(value, list) or len(value) != n:
                return f"{lead} is not a list of {n}"
            for i, item in enumerate(value):
                why = self._walk(item, f"{name}[{i}]", depth + 1, i)
                if why is not None:
                    return why
            return None
        if value is None and self.nullable_items:
            return None
        if self.flags:
            return None if isinstance(value, bool) else f"{lead} is not true or false"
        why = _number_problem(value, integer=False, lo=_at(self.lo, index),
                              hi=_at(self.hi, index), lo_open=self.lo_open,
                              hi_open=self.hi_open, unit=_at(self.unit, index))
        return None if why is None else f"{lead} {why}"


@dataclass(frozen=True)
class Section(_Field):
    """A JSON object whose own fields are checked in turn (names printed as ``key.field``).

    Attributes:
        key: the object's name.
        fields: its fields.
        required, nullable: as for :class:`Num`.
    """

    key: str
    fields: tuple[_Field, ...]
    required: bool = True
    nullable: bool = False

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        if not isinstance(value, dict):
            return f"header field {name} = {_show(value)} is not a JSON object"
        for f in self.fields:
            why = f.check(value, f"{name}.", ctx)
            if why is not None:
                return why
        return None


@dataclass(frozen=True)
class Records(Section):
    """A list of JSON objects, each a :class:`Section` of ``fields`` (names ``key[i].field``).

    Attributes:
        key: the list's name.
        fields: the fields of each item.
        required, nullable: as for :class:`Num`.
    """

    def _problem(self, value: Any, name: str, ctx: _Context) -> str | None:
        if not isinstance(value, list):
            return f"header field {name} = {_show(value)} is not a list"
        for i, item in enumerate(value):
            why = super()._problem(item, f"{name}[{i}]", ctx)
            if why is not None:
                return why
        return None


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

# The engine a file was made on (stickslip_mj.engine.versions), which write_npz stamps into every
# header and the maps keep in their provenance; files written before 0.2.1 have none (they load,
# a map with a one-line warning: stickslip_mj.engine).
_VERSION = dict(pattern=r"[0-9][0-9A-Za-z.+!_-]*", describe="a version number")
ENGINE = Section(engine.FIELD, tuple(Text(k, **_VERSION) for k in ("mujoco", "numpy", "scipy")),
                 required=False)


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
