"""The ``stickslip`` command line: parse, call library functions, print text or JSON.

Each subcommand lives in its own module under :mod:`stickslip_mj.commands` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable taking the parsed
arguments and returning an exit code. Errors a user can fix are raised as :class:`UserError` and
printed as one line, with a non-zero exit and no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from stickslip_mj.errors import SimulationError, UserError

# Subcommand modules, in the order `stickslip --help` lists them.
COMMANDS = (
    "drive",
    "navigate",
    "calibrate",
    "errormap",
    "render",
    "demo",
)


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
        try:
            module = importlib.import_module(f"stickslip_mj.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"stickslip_mj.commands.{name}":
                continue  # not built yet in this checkout
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``stickslip`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"stickslip {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"stickslip {args.command}: simulation failed: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"stickslip {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
