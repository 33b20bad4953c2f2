"""Checks of the commands' arguments: numbers with physical bounds, integers, output paths.

Every command checks all of its arguments here before it builds a model, simulates or writes
anything; each refusal is a :class:`~stickslip_mj.core.errors.UserError` whose one line names the
option, the value given and what is accepted. The bounds are listed in docs/cli.md ("Refusals and
exit statuses").
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import pathlib
import stat
import tempfile

from stickslip_mj.closed_loop.scenario import PhysicsScenario
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.sweep import MAX_THREADS
from stickslip_mj.maps.constraint import DEFAULT_MARGIN
from stickslip_mj.maps.errormap import DEFAULT_AXIS_POINTS
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import check_record_size

MIN_STEPS_PER_CYCLE = 20
"""Timesteps a drive cycle must span at least: the sawtooth's ramp and flyback need them."""

MAX_SEED = 2**63 - 1
"""Largest seed (an int64, as the files record it)."""


MAX_CALIBRATION_GRID = 100
"""Most frequencies per half-direction ``calibrate --grid`` takes (6 runs of 0.11 s each)."""

MAX_ERRORMAP_GRID = 64
"""Most points per axis ``errormap --grid`` takes (N x N runs of 0.11 s: 4096 at this bound)."""

MAX_AXIS_POINTS = 100
"""Most points per favoured half-direction ``errormap --axis-points`` takes (6 runs each)."""

MAX_MARGIN = 10.0
"""Largest ``errormap --margin``: c_ij = (1 + margin) x the measured ratio, 11 times at this."""


def add_constraint_options(p: argparse.ArgumentParser) -> None:
    """Add ``--axis-points`` and ``--margin``: the favoured-direction sweep of (3)-(4)."""
    p.add_argument("--axis-points", type=int, default=DEFAULT_AXIS_POINTS, metavar="M",
                   help=f"speeds per favoured half-direction for (3)-(4) (default "
                        f"{DEFAULT_AXIS_POINTS})")
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                   help=f"c_ij = (1 + margin) * measured ratio (default {DEFAULT_MARGIN})")


def constraint_options(args: argparse.Namespace) -> None:
    """Refuse ``--axis-points`` or ``--margin`` out of bounds (:func:`add_constraint_options`)."""
    integer("--axis-points", args.axis_points, low=2, high=MAX_AXIS_POINTS)
    number("--margin", args.margin, low=0.0, high=MAX_MARGIN,
           why="c_ij = (1 + margin) x the measured ratio")


def _shown(value: object) -> str:
    return repr(value) if isinstance(value, str) else f"{value!r}"


def number(flag: str, value: float | str, *, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False, unit: str = "", why: str = "") -> float:
    """A finite number within ``[low, high]`` (``(low, high]`` with ``low_open``).

    Args:
        flag: The option's name as the user typed it, e.g. ``"--duration"``.
        value: The parsed value (a float) or its text.
        low: Smallest accepted value.
        high: Largest accepted value.
        low_open: Refuse ``low`` itself.
        unit: Unit for the message, e.g. ``"s"``.
        why: Where a bound comes from, for the message (e.g. ``"one drive cycle at 800 Hz"``).

    Returns:
        The value as a float.

    Raises:
        UserError: Not a number, not finite, or out of bounds.
    """
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    ok = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
    if not ok:
        raise UserError(f"{flag} {_shown(value)}{' ' + unit if unit else ''} is not accepted; "
                        f"give {_range(low, high, low_open, unit)}"
                        + (f" ({why})" if why else ""))
    return v


def _range(low: float, high: float, low_open: bool, unit: str) -> str:
    u = f" {unit}" if unit else ""
    if math.isfinite(low) and math.isfinite(high):
        if low_open:
            return f"a finite value > {low:g} and <= {high:g}{u}"
        return f"a finite value from {low:g} to {high:g}{u}"
    if math.isfinite(low):
        return f"a finite value {'>' if low_open else '>='} {low:g}{u}"
    if math.isfinite(high):
        return f"a finite value <= {high:g}{u}"
    return "a finite number"


def integer(flag: str, value: int | str, *, low: int, high: int) -> int:
    """An integer within ``[low, high]``.

    Raises:
        UserError: Not an integer (``2.5``, ``nan``, text) or out of bounds.
    """
    if isinstance(value, bool):
        v = None
    elif isinstance(value, int):
        v = value
    else:
        try:
            f = float(value)
            v = int(f) if math.isfinite(f) and f == int(f) else None
        except (TypeError, ValueError, OverflowError):
            v = None
    if v is None or not low <= v <= high:
        raise UserError(f"{flag} {_shown(value)} is not accepted; give an integer from {low} to "
                        f"{high}")
    return v


def seed(flag: str, value: int) -> int:
    """A random seed, 0..:data:`MAX_SEED`."""
    return integer(flag, value, low=0, high=MAX_SEED)


def threads(flag: str, value: int) -> int:
    """A worker-thread count: 0 (all cores) to :data:`MAX_THREADS`."""
    return integer(flag, value, low=0, high=MAX_THREADS)


def _writable(flag: str, path: pathlib.Path, folder: pathlib.Path) -> None:
    """Refuse ``path`` unless a file can be made in ``folder`` (tried: a probe file, removed)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".stickslip-probe-")
    except OSError as exc:
        raise UserError(f"{flag} {str(path)!r}: cannot write in {str(folder)!r} "
                        f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def _creatable(flag: str, path: pathlib.Path) -> None:
    """Refuse a path whose nearest existing ancestor is not a writable folder."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise UserError(f"{flag} {str(path)!r}: {str(folder)!r} is a file, not a folder")
    _writable(flag, path, folder)


def output_file(flag: str, path: str | os.PathLike, *, suffix: str | None = None
                ) -> pathlib.Path:
    """A file the command will write: not an existing folder, in a folder it can write.

    Args:
        flag: The option's name, e.g. ``"--out"``.
        path: The path given.
        suffix: The required ending, e.g. ``".npz"``.

    Raises:
        UserError: Empty, wrong suffix, an existing folder, or an unwritable place.
    """
    text = os.fspath(path)
    if not text.strip():
        raise UserError(f"{flag} {text!r}: give a file name")
    p = pathlib.Path(text)
    if suffix and p.suffix != suffix:
        raise UserError(f"{flag} {text!r}: give a file name ending in {suffix}")
    if p.is_dir():
        raise UserError(f"{flag} {text!r} is an existing folder; give a file name")
    _room(flag, p, TEMP_ROOM)
    if p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"{flag} {text!r}: the file cannot be overwritten (permission denied)")
    _creatable(flag, p)
    return p


# What a command adds below the path it is given, bytes: a file is written as a hidden temporary
# beside it (".NAME.XXXXXXXX", files.atomic_path); a folder's outputs go through a hidden staging
# folder inside it (".stickslip-staging-XXXXXXXX", outputs.output_set) under names of at most
# NAME_MAX bytes.
TEMP_ROOM = 16
FOLDER_ROOM = 32 + 255


def _room(flag: str, p: pathlib.Path, room: int) -> None:
    """Refuse a path whose outputs (``room`` bytes more, from /) would pass :data:`PATH_MAX`."""
    full = len(os.fsencode(os.path.abspath(p)))
    if full + room >= PATH_MAX:
        raise UserError(f"{flag} {_short(str(p))}: the path is {full} bytes long from /, and "
                        f"what is written there needs {room} more of the {PATH_MAX - 1} bytes "
                        f"a path may have here; give a shorter path")


def output_dir(flag: str, path: str | os.PathLike) -> pathlib.Path:
    """A folder the command will write into: not an existing file, creatable or writable.

    Raises:
        UserError: Empty, an existing file, or an unwritable place.
    """
    text = os.fspath(path)
    if not text.strip():
        raise UserError(f"{flag} {text!r}: give a folder")
    p = pathlib.Path(text)
    if p.exists() and not p.is_dir():
        raise UserError(f"{flag} {text!r} is an existing file; give a folder")
    _room(flag, p, FOLDER_ROOM)
    if p.is_dir():
        _writable(flag, p, p)
    else:
        _creatable(flag, p)
    return p


def drive_frequency(flag: str, frequency: float, *, timestep: float, duration: float) -> float:
    """A stepping frequency the timestep resolves and the measured duration holds a cycle of.

    Args:
        flag: The option's name.
        frequency: Hz.
        timestep: The model's timestep, s: a cycle must span :data:`MIN_STEPS_PER_CYCLE` of them.
        duration: The measured time, s (already checked finite and > 0): it must hold one cycle.

    Raises:
        UserError: Non-finite, above ``1 / (MIN_STEPS_PER_CYCLE * timestep)``, or below
            ``1 / duration``.
    """
    high = 1.0 / (MIN_STEPS_PER_CYCLE * timestep)
    low = 1.0 / duration
    if low > high:
        raise UserError(f"--duration {duration!r} s is not accepted; give at least "
                        f"{MIN_STEPS_PER_CYCLE * timestep:g} s (one drive cycle of "
                        f"{MIN_STEPS_PER_CYCLE} timesteps of {timestep:g} s)")
    return number(flag, frequency, low=low, high=high, unit="Hz",
                  why=f"at most 1/({MIN_STEPS_PER_CYCLE} timesteps of {timestep:g} s); at least "
                      f"one cycle in the measured {duration:g} s")


def physics_run(flag: str, t_end: float | None, scenario: PhysicsScenario, *,
                preset: str | None, runs: int) -> None:
    """The duration of closed-loop physics runs: one control period at least, records in memory.

    Args:
        flag: The option giving ``t_end`` (``"--t-end"``).
        t_end: The duration asked for, s (already checked finite and > 0), or None for the
            scenario's ``physics.t_end``.
        scenario: The scenario (its ``[physics]`` control period and record_every).
        preset: The robot preset (None: the scenario's).
        runs: Simulations in the batch.

    Raises:
        UserError: Shorter than a control period, or records too large for memory
            (:func:`stickslip_mj.physics.sim.check_record_size`, estimated on the robot's model;
            the run checks its own scene again when it starts).
    """
    p = scenario.physics
    if t_end is not None:
        number(flag, t_end, low=p.control_period, unit="s",
               why=f"at least one control period, physics.control_period = "
                   f"{p.control_period:g} s")
    model = build_model(preset or p.preset).model
    duration = p.t_end if t_end is None else t_end
    check_record_size(model, nsim=runs, nstep=duration / model.opt.timestep,
                      record_every=p.record_every, contacts=True)


# The path arguments of the commands (argparse dest -> the option as typed), checked by
# :func:`paths` before any command runs.
PATH_OPTIONS = {"out": "--out", "scenario": "--scenario", "resume": "--resume", "map": "--map",
                "run_file": "RUN.npz"}


def _limit(name: str, default: int) -> int:
    try:
        return int(os.pathconf("/", name))
    except (OSError, ValueError):
        return default


NAME_MAX = _limit("PC_NAME_MAX", 255)
"""Longest file name (one path component) the file system takes, bytes (255 on Linux)."""
PATH_MAX = _limit("PC_PATH_MAX", 4096)
"""Longest path the system takes, bytes (4096 on Linux)."""


def _short(text: str) -> str:
    return repr(text) if len(text) <= 60 else repr(text[:40] + "...") + f" ({len(text)} chars)"


def path(flag: str, value: str | os.PathLike) -> None:
    """Refuse a path the system cannot open: too long, unreadable, a FIFO, socket or device.

    A path that does not exist yet passes (the commands say what they need of it); one that
    exists must be a regular file or a folder, so that nothing blocks reading a FIFO.

    Raises:
        UserError: empty, a component over :data:`NAME_MAX` bytes or the whole over
            :data:`PATH_MAX`, a stat that fails (permissions, a loop of links), or a special
            file.
    """
    text = os.fspath(value)
    if not str(text).strip():
        raise UserError(f"{flag} {text!r}: give a file or folder name")
    raw = os.fsencode(text)
    longest = max(raw.split(b"/"), key=len)
    if len(longest) > NAME_MAX:
        raise UserError(f"{flag} {_short(str(text))}: a path component is {len(longest)} bytes "
                        f"long; file names are at most {NAME_MAX} bytes here")
    if len(raw) >= PATH_MAX:
        raise UserError(f"{flag} {_short(str(text))}: the path is {len(raw)} bytes long; at "
                        f"most {PATH_MAX - 1} here")
    try:
        st = os.stat(text)
    except FileNotFoundError:
        return
    except NotADirectoryError:
        return  # a part of it is a file: the command refuses it with what it needs
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise UserError(f"{flag} {_short(str(text))}: the path is too long") from None
        raise UserError(f"{flag} {_short(str(text))}: {exc.strerror or exc}") from None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise UserError(f"{flag} {_short(str(text))} is not a regular file or a folder (a FIFO, "
                        f"socket or device); give a file or folder")


def path_arg(text: str) -> pathlib.Path:
    """The argparse ``type`` of a path option: an empty text is a usage error, never ``.``.

    Raises:
        argparse.ArgumentTypeError: empty or blank text.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: give a file or folder name")
    return pathlib.Path(text)


def paths(args: argparse.Namespace) -> None:
    """:func:`path` on every path argument of a parsed command line (:data:`PATH_OPTIONS`)."""
    for dest, flag in PATH_OPTIONS.items():
        value = getattr(args, dest, None)
        for v in value if isinstance(value, list) else [value]:
            if v is not None:
                path(flag, v)
