"""Exceptions that carry a one-line message a user can act on."""

from __future__ import annotations


class UserError(Exception):
    """Bad input: an unknown name, a value out of range, a broken or foreign file.

    The message names the offending value and what is accepted; the CLI prints it as one line and
    exits non-zero.
    """


class SimulationError(RuntimeError):
    """MuJoCo raised a warning or the state diverged during a run; no result is returned."""


class EngineMismatchWarning(UserWarning):
    """A data file was made on another MuJoCo version than the one running.

    The engine is part of the physics (docs/engine.md: steps differ by 1-2% between releases and
    some claims change sign), so such a file's numbers are not this engine's. The CLI prints the
    message as one line; the message names the command that regenerates the file.
    """
