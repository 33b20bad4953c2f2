"""Exceptions that carry a one-line message a user can act on."""

from __future__ import annotations


class UserError(Exception):
    """Bad input: an unknown name, a value out of range, a broken or foreign file.

    The message names the offending value and what is accepted; the CLI prints it as one line and
    exits non-zero.
    """


class SimulationError(RuntimeError):
    """MuJoCo raised a warning or the state diverged during a run; no result is returned."""
