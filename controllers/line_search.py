"""Sufficient decrease for a sampled law: a held command shortened where its step would not descend.

Proposition 1 bounds the continuous flow, ``V' = g . u < 0``. The laws are sampled: a command
is held for ``dt``, and where V has a valley narrower than one step the full step can land on
the far wall as high as it started, and the next command, mirrored, back again: a period-2
oscillation that never descends (random world 32 of ``benchmarks/random_worlds.py``: +-8 mm/s
along the body x axis on alternate periods, 0.08 mm steps across a valley narrower than that,
for 80 s). The continuous guarantee does not reach such samples.

:class:`LineSearch` keeps the law's command where its held step already descends enough, and
shortens it otherwise: ``u -> s u`` with the largest ``s = 2^-j`` (``j = 0 .. halvings``) that
meets Armijo's condition on the step of the exact held-twist motion
(:func:`~controllers.se2.se2_step`, no error):

    W(q + step(s u)) <= W(q) + c s dt dW(u),

with ``W`` the law's potential in a form that keeps its precision (``-log(1 - phi)`` for
``shaping = "log"``; ``log phi`` for the law on phi, an increasing function of it with the same
descent directions, whose value keeps the order where phi rounds to 1) and ``dW(u)`` its rate
along the command (``g . u``, divided by phi for ``log phi``). ``s`` scales the whole command, so
its direction is kept: the favoured law still moves along one axis with ``|s u_j| < u_j^max``
(Corollary 1) and ``V' = s g . u < 0`` (Proposition 1) wherever ``u`` descended; a step that
would leave the free set has ``W = inf`` and is shortened too. Commands whose full step meets
the condition are returned unchanged, bit for bit, so the search acts only where the sampled
law would not descend. Where no ``s`` of the ladder does (only rounding can cause it: for a
smooth W every descent direction meets the condition for small enough ``s``), or where a step
rounds to the pose itself (at the goal after arrival), the command is returned unchanged: the
search never makes the law worse than the paper's.
The ``defaults = "paper"`` settings turn it off (``[controller] line_search = false``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.errors import ScenarioError
from controllers.se2 import se2_step
from controllers.shaping import Shaping

ARMIJO = 1e-4
"""Armijo's constant ``c``: the step must realise this fraction of its first-order decrease (the
textbook value, Nocedal and Wright 3.1; any ``c`` in (0, 1) gives the same guarantee)."""
HALVINGS = 30
"""Largest ``j`` of ``s = 2^-j``: 2^-30 of a 0.1 mm step is 1e-13 m, below any valley here."""


def descent_value(log_phi: np.ndarray, shaping: Shaping) -> np.ndarray:
    """``W`` from ``log phi`` ``(n,)``: ``-log(1 - phi)`` (``LOG``) or ``log phi`` (``NONE``).

    ``inf`` where phi rounds to 1 (outside the free set) under ``LOG``.
    """
    if shaping is Shaping.LOG:
        with np.errstate(divide="ignore"):
            return -np.log(-np.expm1(log_phi))
    return np.asarray(log_phi, dtype=float)


@dataclass(frozen=True)
class LineSearch:
    """Shorten held commands whose step would not lower the law's potential (Armijo).

    Attributes:
        dt: Control period, s (> 0): the hold of each command.
        armijo: Armijo's constant ``c`` in (0, 1).
        halvings: Largest number of halvings of the command (>= 1).
    """

    dt: float
    armijo: float = ARMIJO
    halvings: int = HALVINGS

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ScenarioError(f"line search: dt must be > 0 s, got {self.dt}")
        if not (0 < self.armijo < 1):
            raise ScenarioError(f"line search: armijo must be in (0, 1), got {self.armijo}")
        if self.halvings < 1:
            raise ScenarioError(f"line search: halvings must be >= 1, got {self.halvings}")

    def apply(self, nav, shaping: Shaping, q: np.ndarray, u: np.ndarray, g: np.ndarray,
              log_phi: np.ndarray | None = None) -> np.ndarray:
        """Commands ``u`` at configurations ``q``, each row shortened where it would not descend.

        Args:
            nav: The navigation function: ``log_value(q)`` of one row per configuration.
            shaping: The potential the law descends.
            q: Configurations ``(n, 3)``, or ``(n, N, 3)`` for N robots (m, m, rad).
            u: Body velocities, shaped like ``q`` (m/s, m/s, rad/s).
            g: Body-frame gradients of the law's V (``shaping``), shaped like ``q``.
            log_phi: ``log phi`` at ``q`` ``(n,)`` if the caller has it (else evaluated here).

        Returns:
            The commands, shaped like ``u``: rows that descend enough at full length unchanged
            (bit for bit), others times the largest ``2^-j`` that does (unchanged if none).
        """
        shaping = Shaping(shaping)
        n = len(q)
        log0 = np.asarray(nav.log_value(q) if log_phi is None else log_phi, dtype=float)
        rate = np.sum((g * u).reshape(n, -1), axis=1)  # dV/dt along u, one per row
        if shaping is Shaping.NONE:
            rate = rate / np.exp(log0)  # d log phi / dt
        w0 = descent_value(log0, shaping)
        todo = np.flatnonzero((rate < 0) & np.isfinite(w0))
        scale = np.ones(n)
        for j in range(self.halvings + 1):
            if not len(todo):
                break
            s = 0.5 ** j
            trial = se2_step(q[todo].reshape(-1, 3), s * u[todo].reshape(-1, 3), self.dt)
            trial = trial.reshape(q[todo].shape)
            w = descent_value(np.asarray(nav.log_value(trial)), shaping)
            ok = w <= w0[todo] + self.armijo * s * self.dt * rate[todo]
            scale[todo[ok]] = s
            # a step below the poses' resolution (at the goal, after arrival) cannot be tested:
            # shorter ones round to the same pose, so the row keeps its command
            moved = np.any((trial != q[todo]).reshape(len(todo), -1), axis=1)
            todo = todo[~ok & moved]
        if np.all(scale == 1.0):
            return u
        out = u.copy()
        out[scale < 1.0] *= scale[scale < 1.0].reshape((-1,) + (1,) * (u.ndim - 1))
        return out
