"""The ``stickslip`` command line: parse, call library functions, print text or JSON.

Each subcommand lives in its own module under :mod:`stickslip_mj.cli` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable taking the parsed
arguments and returning an exit code. Errors a user can fix are raised as :class:`UserError` (or
the controllers' :class:`~controllers.ScenarioError`) and printed as one line, with a non-zero
exit and no traceback.

Exit statuses: 0 success; 2 bad input (usage, a refused value or file); 3 the simulation failed
(a MuJoCo warning, a diverged state, a non-finite result); 130 interrupted (SIGINT, Ctrl-C);
143 terminated (SIGTERM). SIGTERM raises :class:`Terminated` in the main thread, so that a
command's outputs are cleaned up as they are on Ctrl-C (:mod:`stickslip_mj.core.outputs`).

This module imports only the standard library at its top (and ``stickslip_mj`` imports its
parts on first use), so that Ctrl-C while MuJoCo, numpy and the commands load, the first
seconds of every run, is caught as it is later: exit 130 and one line.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence

from stickslip_mj.core.errors import EngineMismatchWarning, SimulationError, UserError

# Subcommand modules (under stickslip_mj.cli), in the order `stickslip --help` lists them.
COMMANDS = ("drive", "navigate", "calibrate", "errormap", "study", "render", "demo")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that cleanup runs as it does for Ctrl-C."""


def _terminate(signum, frame):  # noqa: ARG001 - signal handler API
    raise Terminated()


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` while a command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand registered."""
    parser = OneLineParser(
        prog="stickslip",
        description="Simulate and steer piezoelectric stick-slip micro-robots in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"stickslip_mj.cli.{name}").register(sub)
    return parser


@contextlib.contextmanager
def _one_line_warnings(prog: str) -> Iterator[None]:
    """Print an :class:`EngineMismatchWarning` as one line ``<prog>: warning: ...`` on stderr."""
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, EngineMismatchWarning):
            print(f"{prog}: warning: {_one_line(message)}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.simplefilter("default", EngineMismatchWarning)  # once per file, never an error
        warnings.showwarning = show
        yield


def _quiet(message: str) -> None:
    """A MuJoCo warning handler that neither prints nor logs (see :func:`main`)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``stickslip`` console script; returns the exit status."""
    with _sigterm_raises():
        try:
            import mujoco

            from controllers import ScenarioError
            from stickslip_mj.cli import _args

            # MuJoCo prints its warnings and appends them to MUJOCO_LOG.TXT in the working
            # folder; the runner reads them from mjData's warning counters and reports them as
            # one line (exit 3), so its own printing and log file are switched off here.
            mujoco.set_mju_user_warning(_quiet)
            parser = build_parser()
            args = parser.parse_args(argv)
        except KeyboardInterrupt as exc:
            return _interrupted("stickslip", exc)
        except ImportError as exc:
            # A signal inside a C extension's initialisation (mujoco's) surfaces as
            # "ImportError: initialization failed" raised from the KeyboardInterrupt.
            cause = _interrupt_in(exc)
            if cause is None:
                raise
            return _interrupted("stickslip", cause)
        try:
            with _one_line_warnings(f"stickslip {args.command}"):
                _args.paths(args)  # every path argument, before any work (OS limits, FIFOs)
                return int(args.func(args) or 0)
        except (UserError, ScenarioError) as exc:
            print(f"stickslip {args.command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except MemoryError:
            print(f"stickslip {args.command}: error: out of memory; ask for a shorter run, a "
                  f"smaller grid or fewer samples", file=sys.stderr)
            return 2
        except SimulationError as exc:
            print(f"stickslip {args.command}: simulation failed: {_one_line(exc)}",
                  file=sys.stderr)
            return 3
        except KeyboardInterrupt as exc:
            return _interrupted(f"stickslip {args.command}", exc)
        except OSError as exc:  # a path the checks could not foresee (a full disk, a race)
            where = f": {exc.filename}" if exc.filename else ""
            print(f"stickslip {args.command}: error: {exc.strerror or _one_line(exc)}{where}",
                  file=sys.stderr)
            return 2


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _interrupt_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (or Terminated) an exception was raised from, if any."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _interrupted(prog: str, exc: KeyboardInterrupt) -> int:
    if isinstance(exc, Terminated):
        print(f"{prog}: terminated", file=sys.stderr)
        return 143
    print(f"{prog}: interrupted", file=sys.stderr)
    return 130

