"""A command's outputs: written together or not at all, and JSON with finite numbers only.

:func:`output_set` stages every file of a command in a hidden folder and moves them into the
target folder only when all of them are written; an error, Ctrl-C (SIGINT) or SIGTERM before that
removes the staging folder, so the target is left as it was. SIGINT and SIGTERM are held back
while the files are moved in, so an interrupted command leaves either the complete set or
nothing. (The ``stickslip`` command line turns SIGTERM into an exception, see
:mod:`stickslip_mj.cli`, so that this cleanup runs for it too.)

:func:`json_text` is the one JSON writer of the commands: a result holding NaN or an infinity is
a :class:`~stickslip_mj.core.errors.SimulationError`, never output.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pathlib
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from typing import Any

from stickslip_mj.core.errors import SimulationError, UserError

STAGING_PREFIX = ".stickslip-staging-"
"""Name prefix of the hidden staging folders (removed on every exit but a hard kill)."""

TEST_PAUSE_ENV = "STICKSLIP_TEST_PAUSE"
"""Test-only: ``STAGE=SECONDS[,STAGE=SECONDS...]`` makes :func:`pause` sleep at named stages.

tests/cli/test_interrupt.py uses it to send signals at known points of ``stickslip navigate``
(stages ``loaded``, ``simulated``, ``trajectory``, ``figure``, ``commit``); nothing else sets it.
"""


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back (main thread only); a held signal arrives on exit."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(
            signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _missing_parents(path: pathlib.Path) -> list[pathlib.Path]:
    """The folders above ``path`` that do not exist yet, outermost first."""
    out = []
    for parent in path.parents:
        if parent.exists():
            break
        out.append(parent)
    return out[::-1]


@contextlib.contextmanager
def output_set(target: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Stage a command's output files and move them into the folder ``target`` together.

    Yields an empty hidden staging folder; write every output there under its final name (the
    caller reports ``target / name``). When the block ends normally:

    * ``target`` does not exist: its missing parents are made and the staging folder, a hidden
      sibling of ``target``, is renamed to ``target`` (one rename);
    * ``target`` is a folder: the staging folder lies inside it and each staged file is moved in
      with :func:`os.replace` (replacing a file of the same name), SIGINT and SIGTERM held back
      meanwhile.

    When the block raises (any exception, KeyboardInterrupt included) the staging folder and the
    parents made for it are removed and ``target`` is left as it was.

    Raises:
        UserError: ``target`` is a file, or a folder cannot be made or written (the OS error).
    """
    target = pathlib.Path(target)
    if target.exists() and not target.is_dir():
        raise UserError(f"output {str(target)!r} is an existing file; give a folder")
    made: list[pathlib.Path] = []
    try:
        with _signals_held():
            if target.is_dir():
                staging = pathlib.Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=target))
            else:
                for folder in _missing_parents(target):
                    folder.mkdir()
                    made.append(folder)
                staging = pathlib.Path(tempfile.mkdtemp(
                    prefix=f".{target.name}{STAGING_PREFIX[1:]}", dir=target.parent))
    except OSError as exc:
        _remove(made)
        raise UserError(f"cannot write the outputs in {str(target)!r}: "
                        f"{exc.strerror or exc}") from None
    try:
        yield staging
        with _signals_held():
            _commit(staging, target)
    except BaseException as exc:
        with _signals_held():
            shutil.rmtree(staging, ignore_errors=True)
            _remove(made)
        if isinstance(exc, OSError):
            where = exc.filename or target
            raise UserError(f"cannot write the outputs in {str(target)!r} ({where}): "
                            f"{exc.strerror or exc}") from None
        raise


@contextlib.contextmanager
def writing(path: str | os.PathLike) -> Iterator[None]:
    """Around the writing of one output file (itself written atomically, stickslip_mj.core.files).

    Raises:
        UserError: The OS refused to write it (a full disk, a folder that went away).
    """
    try:
        yield
    except OSError as exc:
        raise UserError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


def _commit(staging: pathlib.Path, target: pathlib.Path) -> None:
    """Move the staged files into ``target`` (see :func:`output_set`)."""
    if not target.exists():
        os.chmod(staging, 0o777 & ~_umask())
        os.rename(staging, target)
        return
    names = sorted(p.name for p in staging.iterdir())
    for name in names:
        if (target / name).is_dir():
            raise UserError(f"output {str(target / name)!r} is an existing folder; move it or "
                            f"choose another output folder")
    for name in names:
        os.replace(staging / name, target / name)
    staging.rmdir()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove(folders: list[pathlib.Path]) -> None:
    """Remove the (empty) folders made for a staging folder, innermost first."""
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()


def _first_non_finite(data: Any, where: str = "") -> tuple[str, float] | None:
    """The first NaN or infinite float in nested dicts/lists, with its key path."""
    if isinstance(data, float):
        return None if math.isfinite(data) else (where or "value", data)
    if isinstance(data, dict):
        items = ((f"{where}.{k}" if where else str(k), v) for k, v in data.items())
    elif isinstance(data, list | tuple):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(data))
    else:
        return None
    for key, value in items:
        hit = _first_non_finite(value, key)
        if hit is not None:
            return hit
    return None


def json_text(data: Any, *, indent: int | None = None) -> str:
    """``data`` as JSON text, refusing NaN and infinities (``allow_nan=False``).

    Raises:
        SimulationError: a value is not finite; the message names its key path.
    """
    hit = _first_non_finite(data)
    if hit is not None:
        raise SimulationError(f"the result {hit[0]} is {hit[1]}, not a finite number; nothing "
                              f"is reported")
    return json.dumps(data, allow_nan=False, indent=indent)


def check_finite(data: Any) -> None:
    """Raise :class:`SimulationError` if ``data`` holds a NaN or an infinity (see json_text)."""
    json_text(data)


def pause(stage: str) -> None:
    """Test-only: sleep at a named stage when :data:`TEST_PAUSE_ENV` asks for it.

    Before sleeping it writes ``test pause at STAGE`` to stderr, so a test knows where the
    command is when it sends a signal.
    """
    spec = os.environ.get(TEST_PAUSE_ENV)
    if not spec:
        return
    import sys
    import time

    for item in spec.split(","):
        name, _, seconds = item.partition("=")
        if name.strip() == stage:
            print(f"test pause at {stage}", file=sys.stderr, flush=True)
            time.sleep(float(seconds))
