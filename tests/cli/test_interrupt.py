"""Interrupting ``stickslip navigate``: SIGINT and SIGTERM leave the whole output set or nothing.

A short kinematic run (scenarios/short.toml, 300 control periods, a trajectory and three figures)
runs as a subprocess of the console script. The test-only variable STICKSLIP_TEST_PAUSE
(stickslip_mj.core.outputs.pause) makes it announce a named stage on stderr and wait there, so the
signal arrives at a known point: after loading, after simulating, after the trajectory, after
the first figure, just before the files are moved into place. Further runs get the signal at
several delays after the figure stage begins, without waiting. Each run must end with the
complete output set (exit 0) or with the output folder as it was (exit 130 for SIGINT, 143 for
SIGTERM, with one line saying so), and no hidden temporary file anywhere.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STICKSLIP = Path(sys.executable).parent / "stickslip"
SHORT = ROOT / "scenarios" / "short.toml"
STEM = "short_kinematic_favoured"
COMPLETE = {f"{STEM}.npz", "fig5_trajectories_kinematic_favoured.png",
            "fig6_distance_kinematic_favoured.png", "fig7_actuations_kinematic_favoured.png"}
EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _start(out: Path, pause: str | None) -> subprocess.Popen:
    """The command, waiting at ``pause`` (``"STAGE=SECONDS"``) if given."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("STICKSLIP_TEST_PAUSE", None)
    if pause is not None:
        env["STICKSLIP_TEST_PAUSE"] = pause
    # SIGINT back to its default, so that Python installs its Ctrl-C handler in the child even
    # where this test runs with SIGINT ignored (a background job).
    return subprocess.Popen(
        [str(STICKSLIP), "navigate", "--model", "kinematic", "--scenario", str(SHORT), "--out",
         str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(proc: subprocess.Popen, line: str) -> list[str]:
    """Read stderr until ``line`` appears (the child then waits); the lines read."""
    seen = []
    while True:
        got = proc.stderr.readline()
        assert got, f"the command ended before {line!r}: {seen}"
        seen.append(got.rstrip("\n"))
        if seen[-1] == line:
            return seen


def _hidden(folder: Path) -> list[str]:
    return [str(p) for p in folder.rglob(".*")]


def _outcome(proc: subprocess.Popen, sig: int, out: Path, before: set[str]) -> int:
    """Check the end state of an interrupted (or finished) run; its exit status.

    Whatever the moment, the folder holds what it held before plus nothing or the complete set.
    Exit 130/143 with one line if the command was interrupted (possibly just after its files
    were moved in, while the signal was held back); 0 if it finished first; -signal if the
    signal arrived after the command had returned, as the interpreter exited.
    """
    _, err = proc.communicate(timeout=120)
    rc = proc.returncode
    lines = [ln for ln in err.splitlines() if not ln.startswith("test pause at")]
    names = {p.name for p in out.iterdir()} if out.exists() else set()
    assert names - before in (set(), COMPLETE), names
    assert before <= names
    status, word = EXIT[sig]
    assert rc in (0, status, -sig), err
    if rc == status:
        assert lines == [f"stickslip navigate: {word}"], err
    else:
        assert names - before == COMPLETE
    assert all((out / name).stat().st_size > 0 for name in names - before)
    assert not _hidden(out.parent), _hidden(out.parent)
    return rc


@pytest.mark.parametrize("stage", ["loaded", "simulated", "trajectory", "figure", "commit"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_at_a_stage_leaves_nothing(tmp_path, sig, stage):
    # Half the runs write into a new folder (renamed into place), half into an existing one
    # that already holds a file (the files are moved in one by one).
    existing = (sig == signal.SIGINT) == (stage in ("simulated", "figure"))
    out = tmp_path / "out"
    before = set()
    if existing:
        out.mkdir()
        (out / "keep.txt").write_text("a file from before")
        before = {"keep.txt"}
    proc = _start(out, f"{stage}=60")  # the signal cuts the wait short
    _wait_for(proc, f"test pause at {stage}")
    proc.send_signal(sig)
    assert _outcome(proc, sig, out, before) == EXIT[sig][0]
    assert {p.name for p in out.iterdir()} == before if out.exists() else not before


@pytest.mark.parametrize("delay,sig", [(0.0, signal.SIGTERM), (0.5, signal.SIGINT),
                                       (1.2, signal.SIGTERM)])
def test_signal_during_the_figures_leaves_all_or_nothing(tmp_path, delay, sig):
    out = tmp_path / "out"
    # A pause of 0 s at "simulated" only announces that the output stage begins.
    proc = _start(out, "simulated=0")
    _wait_for(proc, "test pause at simulated")
    time.sleep(delay)
    proc.send_signal(sig)
    _outcome(proc, sig, out, set())
