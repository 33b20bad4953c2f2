"""A sweep's resume folder: fingerprints of a sweep, and one checked ``.npz`` per finished task.

With ``resume=DIR`` (:meth:`stickslip_mj.core.sweep.Sweeper.run`) each finished task's result is
kept in DIR as one atomically written ``.npz`` (:class:`ResumeStore`), checked, when written and
when read back, by the schema its result type gives for its task (:class:`Resumable`,
:class:`Stored`, :class:`stickslip_mj.core.schema.Schema`); a sweep interrupted and run again with
the same DIR computes only the tasks that are missing, and a kept file that is damaged, edited or
misplaced is refused by name. DIR records a :func:`fingerprint` of the task function and every spec
(:func:`canonical`), and a sweep with other settings refuses it.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import atomic_path
from stickslip_mj.core.schema import Array, Check, Exact, Schema, Section, _Field


def canonical(obj: Any) -> Any:
    """A JSON-ready form of a task spec that says exactly what it holds (for fingerprints).

    Dataclasses become their type name and fields, enums their value, mappings their items in
    order, arrays their dtype, shape and a hash of their bytes; floats keep every bit (JSON
    writes their shortest round-trip form).

    Raises:
        TypeError: a value of another kind (a spec must be plain data).
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": f"{type(obj).__module__}.{type(obj).__qualname__}",
                **{f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, enum.Enum):
        return canonical(obj.value)
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else repr(obj)
    if isinstance(obj, np.generic):
        return canonical(obj.item())
    if isinstance(obj, Mapping):
        return {"__items__": [[canonical(k), canonical(v)] for k, v in obj.items()]}
    if isinstance(obj, list | tuple):
        return [canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"dtype": a.dtype.str, "shape": list(a.shape),
                "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"a task spec holds plain data only, not {type(obj).__name__}")


def fingerprint(fn: Callable, specs: Sequence[Any]) -> str:
    """sha256 over the task function's name and every spec (:func:`canonical`), hex."""
    text = json.dumps({"function": f"{fn.__module__}.{fn.__qualname__}",
                       "tasks": [canonical(s) for s in specs]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


INDEX = "sweep.json"
"""The file in a resume folder that says which sweep it holds."""
TASK_FORMAT = "stickslip_mj.sweep_task"
TASK_VERSION = 2
"""Version 2: every task file is checked against its result type's :class:`Stored` schema."""


@dataclass(frozen=True)
class Stored:
    """What a kept task result holds, for :class:`stickslip_mj.core.schema.Schema` to check.

    Attributes:
        fields: the result's non-array fields (numbers, text, tuples), in the header's
            ``fields`` object.
        arrays: the result's array fields, with dtype, shape, range and finiteness.
        checks: consistency between them and with the task spec: each takes the ``fields``
            object and the arrays and says why they disagree, or None.
        tuples: the fields that are tuples (JSON keeps them as lists).
    """

    fields: tuple[_Field, ...] = ()
    arrays: tuple[Array, ...] = ()
    checks: tuple[Check, ...] = ()
    tuples: tuple[str, ...] = ()


class Resumable(Protocol):
    """A result type a resume folder keeps: a dataclass that says what its stored form holds.

    ``stored(spec)`` depends on the task's spec, so a kept result is checked against the run it
    belongs to (which robot, how many drives, which settings), not only for its form.
    """

    @classmethod
    def stored(cls, spec: Any) -> Stored:
        """The schema of the kept result of the task ``spec``."""


def _in_fields(check: Check) -> Check:
    """A :class:`Stored` check run on the header's ``fields`` object."""
    return lambda header, arrays: check(header["fields"], arrays)


class ResumeStore:
    """A resume folder: one atomically written ``task-NNNNN.npz`` per finished task.

    Args:
        path: the folder (made if missing).
        fn: the task function.
        specs: the sweep's specs.
        result_type: the dataclass the results are (:class:`Resumable`); its ``numpy.ndarray``
            fields are stored as arrays, the others (numbers, text, booleans, None, tuples of
            them) in the header, and both are checked by its ``stored(spec)`` when read back.
        settings: the settings the sweep was made with, in words, for the refusal message.

    Raises:
        UserError: ``path`` is a file, a folder of something else, or holds a sweep made with
            other settings (or another task function or number of tasks).
    """

    def __init__(self, path: str | os.PathLike, fn: Callable, specs: Sequence[Any],
                 result_type: type, *, settings: Mapping[str, Any] | None = None):
        if not (dataclasses.is_dataclass(result_type) and isinstance(result_type, type)):
            raise TypeError("a resumable sweep needs a dataclass result_type")
        if not callable(getattr(result_type, "stored", None)):
            raise TypeError("a resumable sweep needs a result_type with stored(spec)")
        self.path = pathlib.Path(path)
        self.result_type = result_type
        self.specs = list(specs)
        self.ntasks = len(specs)
        self.fingerprint = fingerprint(fn, specs)
        settings = dict(settings or {})
        flag = f"--resume {str(self.path)!r}"
        if self.path.exists() and not self.path.is_dir():
            raise UserError(f"{flag} is an existing file; give a folder")
        index = self.path / INDEX
        if index.is_file():
            try:
                made = json.loads(index.read_text())
                theirs = made["fingerprint"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise UserError(f"{flag}: {INDEX} is unreadable ({type(exc).__name__}); give "
                                f"another folder") from None
            if theirs != self.fingerprint:
                raise UserError(f"{flag} holds a sweep made with other settings "
                                f"({_difference(made.get('settings', {}), settings)}); "
                                f"give a new folder, or the settings it was made with")
        elif self.path.is_dir() and any(self.path.iterdir()):
            raise UserError(f"{flag} is a folder of other files (no {INDEX}); give a new or "
                            f"empty folder")
        else:
            body = dict(format="stickslip_mj.sweep", version=1, fingerprint=self.fingerprint,
                        function=f"{fn.__module__}.{fn.__qualname__}", tasks=self.ntasks,
                        settings=settings)
            try:
                with atomic_path(index) as tmp:
                    pathlib.Path(tmp).write_text(json.dumps(body, indent=1, default=str))
            except OSError as exc:
                raise UserError(f"{flag}: cannot write there ({exc.strerror or exc})") from None

    def file(self, i: int) -> pathlib.Path:
        """Where task ``i``'s result is kept."""
        return self.path / f"task-{i:05d}.npz"

    def schema(self, i: int) -> Schema:
        """The schema of task ``i``'s file: this sweep and task, and the result it holds."""
        stored = self.result_type.stored(self.specs[i])
        names = [f.name for f in dataclasses.fields(self.result_type)]
        arrays = {a.name for a in stored.arrays}
        return Schema(
            what="sweep result", format=TASK_FORMAT, version=TASK_VERSION,
            fields=(Exact("fingerprint", self.fingerprint), Exact("index", i),
                    Exact("tasks", self.ntasks),
                    Exact("names", [n for n in names if n not in arrays]),
                    Section("fields", stored.fields),
                    Exact("tuples", list(stored.tuples))),
            arrays=stored.arrays, checks=tuple(_in_fields(c) for c in stored.checks))

    def load(self, i: int) -> Any | None:
        """Task ``i``'s stored result, or None if it has not finished.

        Raises:
            UserError: the file is damaged, not a file, belongs to another sweep or task, or
                holds a result its type's schema refuses (wrong type, dtype, shape, range,
                non-finite, inconsistent with itself or with the task spec); the message names
                the file and the field.
        """
        path = self.file(i)
        fix = "; remove it to compute that task again, or give a new --resume folder"
        if not path.exists():
            return None
        if not path.is_file():
            raise UserError(f"sweep result {path} is not a file{fix}")
        try:
            data = self.schema(i).read(path)
        except UserError as exc:
            raise UserError(f"{exc}{fix}") from None
        values = dict(data.header["fields"])
        for name in data.header["tuples"]:
            values[name] = tuple(values[name])
        return self.result_type(**values, **data.arrays)

    def save(self, i: int, result: Any) -> None:
        """Keep task ``i``'s result (atomically: a reader never sees half a file).

        It is checked as :meth:`load` will check it before anything is written.
        """
        arrays, fields = {}, {}
        for f in dataclasses.fields(result):
            value = getattr(result, f.name)
            if isinstance(value, np.ndarray):
                arrays[f.name] = value
            else:
                fields[f.name] = list(value) if isinstance(value, tuple) else value
        self.schema(i).write(self.file(i), dict(
            fingerprint=self.fingerprint, index=i, tasks=self.ntasks, names=list(fields),
            fields=fields, tuples=list(self.result_type.stored(self.specs[i]).tuples)), arrays)


def _difference(theirs: Mapping[str, Any], ours: Mapping[str, Any]) -> str:
    """The settings that differ, in words (``grid 5 there, 3 here``)."""
    keys = [k for k in dict.fromkeys([*theirs, *ours]) if theirs.get(k) != ours.get(k)]
    if not keys:
        return "the task specs differ"
    return ", ".join(f"{k} {theirs.get(k)!r} there, {ours.get(k)!r} here" for k in keys[:4])
