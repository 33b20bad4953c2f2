"""What a heavy command will cost before it runs: an estimate printed, an absurd one refused.

``render`` counts video frames (:data:`stickslip_mj.render.video.FRAME_COST_S` each); ``calibrate``,
``errormap`` and ``study`` count simulated seconds: open-loop measurement runs of
:class:`~stickslip_mj.maps.measure.Timing`'s duration and closed-loop episodes, at
:data:`SIM_COST_S` of one core each, shared out over the cores the run uses. Over
:data:`MAX_COST_S` the command is refused unless ``--allow-long`` is given.
"""

from __future__ import annotations

import os
import sys

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.sweep import THREADS, Scheduler
from stickslip_mj.maps.calibration import calibration_runs
from stickslip_mj.maps.errormap import axis_runs
from stickslip_mj.maps.measure import Timing
from stickslip_mj.render.video import MAX_RENDER_S, duration_text

SIM_COST_S = 9.0
"""One core's CPU seconds per simulated second of one robot (timestep 2 us), measured by
benchmarks/command_cost.py on this 2-core machine under load (docs/reliability.md "Cost
estimates"): calibrate, errormap and a one-robot study took 9.5, 10.4 and 10.2 CPU s per
simulated s, about 8.5-9.3 after their ~3 s of start-up. benchmarks/closed_loop.py measured
5.9-6.9 s of wall per simulated s of the closed loop on a quieter machine (docs/closed_loop.md
"Cost"): the constant is the loaded machine's, so the estimate errs long where it is quiet."""

__all__ = ["axis_runs", "calibration_runs", "cores", "guard", "simulated_seconds"]

NOTE_S = 60.0
"""An estimate over this is printed (stderr) before the run, as render's note; a shorter job's
refusals stay one line."""

MAX_COST_S = MAX_RENDER_S
"""The longest estimated run a command starts without ``--allow-long`` (an hour, as render's)."""

ACCURACY = "CPU time, +-20 %"
"""How close the estimate was to the measured CPU time: 0.87-0.95 of it for the three jobs of
benchmarks/command_cost.py; wall time on a machine shared with other work was 3-6x the CPU."""


def cores(sched: Scheduler, tasks: int) -> int:
    """The cores a sweep of ``tasks`` parallel tasks uses here (1 on a remote scheduler)."""
    here = os.cpu_count() or 1
    if sched.kind == THREADS:
        n = sched.nthread or here
    elif sched.kind == "address":
        n = 1  # the cluster's size is not known here: one core's time, an upper bound
    else:
        n = sched.workers or here
    return max(1, min(n, tasks))


def simulated_seconds(runs: int, episodes_s: float = 0.0) -> float:
    """Simulated time of ``runs`` measurement runs and ``episodes_s`` of closed loop, s."""
    return runs * Timing().duration + episodes_s


def guard(what: str, simulated_s: float, ncores: int, *, allow_long: bool, fix: str,
          quiet: bool = False) -> str | None:
    """Refuse an estimate over :data:`MAX_COST_S`; the line to print for one over :data:`NOTE_S`.

    Args:
        what: The job, e.g. ``"calibrate --grid 10"``.
        simulated_s: Its simulated time (:func:`simulated_seconds`), s.
        ncores: The cores it shares out over (:func:`cores`).
        allow_long: ``--allow-long`` was given.
        fix: What to lower instead, e.g. ``"lower --grid"``.
        quiet: Print nothing (``--json``).

    A job over :data:`MAX_COST_S` runs only with ``allow_long``.

    Returns:
        ``"estimate: ..."`` for :func:`say` once the job's workers are up (so that a refusal
        before, as a scheduler that cannot be reached, stays one line), or None.

    Raises:
        UserError: One line with the estimate, its basis and the fix.
    """
    wall = simulated_s * SIM_COST_S / ncores
    text = (f"{what}: {simulated_s:.4g} simulated s at about {SIM_COST_S:g} s each on "
            f"{ncores} core{'s' if ncores > 1 else ''} is about {duration_text(wall)} "
            f"({ACCURACY})")
    if wall > MAX_COST_S and not allow_long:
        raise UserError(f"{text}, over {duration_text(MAX_COST_S)}; {fix}, or give "
                        f"--allow-long to run it anyway")
    return f"estimate: {text}" if wall > NOTE_S and not quiet else None


def say(line: str | None) -> None:
    """Print :func:`guard`'s line on stderr (nothing for None)."""
    if line is not None:
        print(line, file=sys.stderr)
