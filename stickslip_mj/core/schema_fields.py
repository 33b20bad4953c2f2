"""A data file's header fields, declared: numbers, texts, exact values, arrays of numbers.

:class:`Num`, :class:`Text`, :class:`Exact` and :class:`Numbers`, nested in :class:`Section`
and :class:`Records`, each check one JSON value of a header and name it in a one-line problem;
:class:`stickslip_mj.core.schema.Schema` runs them with the arrays' checks (the public names are
imported from there).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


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
