"""Versioned ``.npz`` data files: atomic writing, one validating reader, the shipped-map lookup.

Every data file the package writes (a trajectory, an inverse map, an error map) is one compressed
``.npz``: named numeric arrays plus an entry ``header`` holding a JSON object that starts with
``format`` and ``version``. :func:`write_npz` writes one atomically (through :func:`atomic_path`:
a reader, or a crash, never sees a half-written file: the target either keeps its old content or
gets the complete new one). :func:`read_npz` opens one without ever unpickling and turns every
kind of corruption into a one-line :class:`~stickslip_mj.core.errors.UserError` naming the file;
:class:`stickslip_mj.core.schema.Schema` then checks every field a file type declares.

:func:`shipped` says where a shipped data file lives; whether a map was made on the model in use
is :mod:`stickslip_mj.maps.provenance`'s question (this base layer knows no model).
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import tempfile
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resources import DATA_DIR


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary file name beside ``path`` (same suffix).

    On success the file is given mode 0644 and renamed onto ``path``; on any error it is deleted.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


def atomic_savez(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> pathlib.Path:
    """``np.savez_compressed`` to a temporary file beside ``path``, then rename onto it.

    Args:
        path: the ``.npz`` file to write.
        arrays: entry name -> array.

    Returns:
        ``path``.
    """
    path = pathlib.Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path


HEADER = "header"  # the entry that holds the JSON header

# What each of the package's file formats is, for the refusal of a file given in another's place.
KINDS = {
    "stickslip_mj.trajectory": "a physics trajectory, which `stickslip render` replays",
    "stickslip_mj.control_log": "the control-rate log of a physics run; render its trajectory, "
                                "the file without _control",
    "stickslip_mj.team_log": "the control-rate log of a team run; render the robots' files, "
                             "STEM_robot0.npz STEM_robot1.npz ...",
    "stickslip_mj.kinematic_run": "the log of a kinematic run, which has no physics to "
                                  "replay; run --model physics for a trajectory",
    "stickslip_mj.kinematic_team_run": "the log of a kinematic team run, which has no physics "
                                       "to replay; run --model physics for the robots' "
                                       "trajectories",
    "stickslip_mj.inverse_map": "an inverse map (stickslip calibrate)",
    "stickslip_mj.whole_space": "a whole-space map (stickslip calibrate --space whole)",
    "stickslip_mj.errormap": "an error map (stickslip errormap)",
    "stickslip_mj.sweep_task": "a task result of a --resume folder",
}


def write_npz(path: str | os.PathLike, format: str, version: int, header: Mapping[str, Any],
              arrays: Mapping[str, np.ndarray]) -> pathlib.Path:
    """Write a versioned data file atomically: compressed arrays plus a JSON header.

    The header is stored as ``{"format": format, "version": version, **header}`` in the entry
    ``header``, with ``engine`` (:func:`stickslip_mj.core.engine.versions`, the MuJoCo, numpy and
    scipy versions) added unless ``header`` carries one (a file rewritten from what was read keeps
    the engine it was made on); nothing is pickled.

    Args:
        path: the ``.npz`` file to write.
        format: the file type, e.g. ``"stickslip_mj.trajectory"``.
        version: the layout version the reader checks.
        header: JSON-serialisable fields (``format``/``version`` in it must agree).
        arrays: entry name -> numeric array.

    Returns:
        ``path``.

    Raises:
        ValueError: an array called ``header``, an object array, or a ``format``/``version`` in
            ``header`` that disagrees.
    """
    head: dict[str, Any] = {"format": format, "version": version}
    for key, value in head.items():
        if key in header and header[key] != value:
            raise ValueError(f"header {key} {header[key]!r} disagrees with {value!r}")
    head.update((k, v) for k, v in header.items() if k not in head)
    head.setdefault(engine.FIELD, engine.versions())
    out = {}
    for key, value in arrays.items():
        a = np.asarray(value)
        if key == HEADER or a.dtype.hasobject:
            raise ValueError(f"entry {key!r}: a data file holds numeric arrays besides its "
                             f"{HEADER!r}, never Python objects")
        out[key] = a
    out[HEADER] = np.array(json.dumps(head))
    return atomic_savez(path, out)


@dataclass(frozen=True)
class NpzData:
    """What :func:`read_npz` found in a data file.

    Attributes:
        path: the file.
        header: the JSON header, ``format`` and ``version`` included.
        arrays: every other entry, name -> array.
    """

    path: pathlib.Path
    header: dict
    arrays: dict[str, np.ndarray]


def read_npz(path: str | os.PathLike, *, what: str, format: str, version: int,
             hint: str | None = None) -> NpzData:
    """Open a versioned data file and check its format and version (never unpickling).

    Args:
        path: the ``.npz`` file.
        what: the file type in messages, e.g. ``"inverse map"``.
        format: the expected ``format``.
        version: the expected ``version``.
        hint: how to make the file, appended to the messages for a missing file or another
            version.

    Returns:
        Header and arrays.

    Raises:
        UserError: one line naming the file and what is wrong: missing, not an ``.npz`` (zip)
            archive, truncated or damaged, no or an unreadable header, another format or version,
            an entry that is not a numeric array or holds pickled objects.
    """
    path = pathlib.Path(path)
    tail = f"; {hint}" if hint else ""
    if path.is_dir():
        raise UserError(f"{what} {path} is a folder; give the .npz file{tail}")
    if not path.exists():
        raise UserError(f"{what} {path} does not exist{tail}")
    if not path.is_file():
        raise UserError(f"{what} {path} is not a regular file (a FIFO, socket or device); give "
                        f"the .npz file")
    corrupt = f"{what} {path} is corrupt"
    if not zipfile.is_zipfile(path):
        raise UserError(f"{corrupt}: it is not a complete .npz (zip) archive")
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise UserError(f"{corrupt}: {type(exc).__name__}: {exc}") from None
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:  # numpy would silently read the last copy
        raise UserError(f"{corrupt}: entry {twice[0]!r} is in the archive more than once")
    entries: dict[str, Any] = {}
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            for key in z.files:
                try:
                    entries[key] = z[key]
                except ValueError as exc:
                    if "allow_pickle" not in str(exc):
                        raise
                    raise UserError(f"{what} {path}: entry {key!r} holds pickled Python objects, "
                                    f"which are never loaded; a data file holds numeric "
                                    f"arrays only") from None
    except UserError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        reason = " ".join(str(exc).split()) or "unreadable"
        raise UserError(f"{corrupt}: {type(exc).__name__}: {reason}") from None
    raw = entries.pop(HEADER, None)
    if raw is None:
        raise UserError(f"{corrupt}: it has no {HEADER!r} entry")
    if not (isinstance(raw, np.ndarray) and raw.shape == () and raw.dtype.kind == "U"):
        raise UserError(f"{corrupt}: its {HEADER!r} entry is not one text string")
    try:
        header = json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise UserError(f"{corrupt}: its header is not valid JSON ({exc.msg} at character "
                        f"{exc.pos})") from None
    if not isinstance(header, dict):
        raise UserError(f"{corrupt}: its header is not a JSON object")
    if header.get("format") != format:
        theirs = header.get("format")
        known = f" ({KINDS[theirs]})" if isinstance(theirs, str) and theirs in KINDS else ""
        raise UserError(f"{path} is not a stickslip_mj {what}: its format is "
                        f"{theirs!r}{known}, expected {format!r}")
    got = header.get("version")
    if type(got) is not int or got != version:
        raise UserError(f"{what} {path} has format version {got!r}; this build reads "
                        f"{version}{tail}")
    for key, value in entries.items():
        if not isinstance(value, np.ndarray):
            raise UserError(f"{corrupt}: entry {key!r} is not a numpy array")
    return NpzData(path, header, entries)


def remake(path: str | os.PathLike, command: str, *, folder: bool = False) -> str:
    """How to remake a data file: ``command --out path``, never onto a file the package ships.

    Args:
        path: the file that was refused.
        command: the command that makes it, without ``--out``.
        folder: the command's ``--out`` is the folder the file is written into.

    Returns:
        The advice, e.g. ``"regenerate it with `stickslip calibrate --preset nominal --out
        m.npz`"``; for a shipped file, to reinstall the package or make one's own file and
        pass it instead.
    """
    p = pathlib.Path(path)
    try:
        ships = p.resolve().is_relative_to(DATA_DIR.resolve())
    except OSError:
        ships = False
    if ships:
        return (f"the shipped file does not fit this installation: reinstall stickslip_mj, or "
                f"make your own with `{command} --out {p.stem if folder else p.name}` and use "
                f"that file")
    return f"regenerate it with `{command} --out {p.parent if folder else p}`"


_SHIPPED = {"map": "map_{preset}.npz", "errormap": "errormap_{preset}_{plane}.npz",
            "whole": "whole_{preset}.npz"}


def shipped(kind: str, preset: str, plane: str | None = None) -> pathlib.Path:
    """Where a shipped data file lives, in ``core.resources.DATA_DIR`` (it may not exist).

    Args:
        kind: ``"map"`` (the inverse map of a preset), ``"errormap"`` (an error map) or
            ``"whole"`` (the whole-space measurement, maps.whole_space).
        preset: the preset's name.
        plane: the error map's plane (``"xy"``, ``"x-theta"``, ``"y-theta"``); only for
            ``"errormap"``.

    Returns:
        The path.

    Raises:
        ValueError: an unknown kind, or a plane given for a map or missing for an error map.
    """
    if kind not in _SHIPPED:
        raise ValueError(f"unknown shipped kind {kind!r}; known: {', '.join(_SHIPPED)}")
    if (plane is None) == (kind == "errormap"):
        need = "needs a" if kind == "errormap" else "takes no"
        raise ValueError(f"a shipped {kind} {need} plane")
    return DATA_DIR / _SHIPPED[kind].format(preset=preset, plane=plane)
