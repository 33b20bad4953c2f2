"""The heavy commands' cost estimates against the CPU time they take (issue 26 item 2).

Runs small ``calibrate``, ``errormap`` and ``study`` jobs on one thread as subprocesses and
prints, for each, the estimate the command makes (simulated s x
:data:`stickslip_mj.cli._cost.SIM_COST_S`) beside the child's CPU time (user + sys, which
a loaded machine inflates less than wall time) and their ratio. The CPU time includes the ~3 s
of imports and model building of every command, so the smallest jobs read high. Usage::

    .venv/bin/python benchmarks/command_cost.py
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stickslip_mj.cli import _cost

ROOT = Path(__file__).resolve().parents[1]
# (name, argv, --out, runs, closed-loop s): the estimate is _cost's, as the command makes it.
JOBS = (
    ("calibrate --grid 4", ["calibrate", "--grid", "4", "--nthread", "1"], "m.npz",
     _cost.calibration_runs(4), 0.0),
    ("errormap --grid 3 --axis-points 2", ["errormap", "--plane", "xy", "--grid", "3",
                                           "--axis-points", "2", "--nthread", "1"], "e",
     9 + _cost.axis_runs(2), 0.0),
    ("study 1 robot, grid 2, 2 points, 0.5 s", ["study", "--robots", "1", "--grid", "2",
                                                "--axis-points", "2", "--t-end", "0.5",
                                                "--scenario", "physics_short",
                                                "--nthread", "1"], "s",
     _cost.calibration_runs(2) + _cost.axis_runs(2), 2 * 0.5),
)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    """Print the table."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    cmd = [sys.executable, "-c", "import sys; from stickslip_mj.cli import main; "
                                 "sys.exit(main())"]
    print(f"SIM_COST_S = {_cost.SIM_COST_S} s of one core per simulated s")
    print("| job | estimate (s) | CPU (s) | wall (s) | CPU / estimate |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv, out, runs, loop in JOBS:
            est = _cost.simulated_seconds(runs, loop) * _cost.SIM_COST_S
            c0, t0 = _cpu(), time.perf_counter()
            subprocess.run([*cmd, *argv, "--out", str(Path(tmp) / out)], env=env,
                           capture_output=True, text=True, check=True)
            cpu, wall = _cpu() - c0, time.perf_counter() - t0
            print(f"| {name} | {est:.3g} | {cpu:.3g} | {wall:.3g} | {cpu / est:.2f} |",
                  flush=True)


if __name__ == "__main__":
    main()
