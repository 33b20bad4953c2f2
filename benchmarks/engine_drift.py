"""Engine drift: the headline numbers measured on two MuJoCo versions, side by side.

The engine is part of the physics. This script measures, on the engine of the interpreter that
runs it, the numbers docs/ and the tests rest on:

- the step per cycle at the regular drive points of the convergence study (x 350 Hz 90 V,
  theta 600 Hz 150 V) and at the exact-reference points (x 50, 100, 200 Hz 150 V, with the
  event-driven Coulomb reference, which no engine touches);
- the top speed (x 1.4 kHz 150 V) against the ideal stroke * f;
- the zero-step amplitude (x 500 Hz, the largest amplitude whose step is below 2% of the full);
- the favoured and mixed errors at the test's point (as-built, x 400 Hz + y 280 Hz, 150 V) and
  over a 5 x 5 xy error map (as-built, the shipped inverse map, the default drive);
- Section IV on the physics (paper_sim, as-built, both laws): the time to 100 um.

Every robot, map and drive is the same on both engines (the shipped inverse map is used on both,
so the same request gives the same waveforms); only the engine differs. The claims at the end
are the sign tests the suite asserts: a claim whose sign differs between two versions is not a
property of the robot.

    python benchmarks/engine_drift.py [--quick] [--out FILE.json]        # this engine only
    python benchmarks/engine_drift.py --python .venv/bin/python --python OTHER/bin/python
                                                                        # each in its own venv
    python benchmarks/engine_drift.py --compare A.json B.json           # two saved runs

`make drift OTHER=4.1.0` builds the second venv from requirements.lock with that MuJoCo and runs
the second form (docs/engine.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

AXES_POINT = (400.0, 280.0, 150.0)  # tests/maps/test_locomotion.py: x Hz, y Hz, V
LEVER = np.array([1.0, 1.0, 0.01])  # theta as foot arc at the 10 mm leg radius


def _steps(built, drives):
    from stickslip_mj.maps.measure import measure

    return measure(built, drives, nthread=2).step_per_cycle


def measure_here(quick: bool, timestep: float | None = None) -> dict:
    """Every headline number on this interpreter's engine, as a flat dict of rows.

    ``timestep`` (s) replaces the presets' timestep (benchmarks/claims_spread.py: the spread
    over the convergence settings); the shipped inverse map is used as it is, so the same
    request gives the same waveforms at every timestep.
    """
    from stickslip_mj.core import engine
    from stickslip_mj.core.errors import EngineMismatchWarning
    from stickslip_mj.maps.calibration import InverseMap
    from stickslip_mj.maps.errormap import measure_errormap
    from stickslip_mj.maps.locomotion import DriveSetting, amplitude_sweep
    from stickslip_mj.maps.measure import Timing, measure
    from stickslip_mj.physics.drive import Axis, AxisCommand
    from stickslip_mj.physics.model import build_model
    from stickslip_mj.physics.params import get_preset
    from stickslip_mj.validation import reference as ref

    # The shipped maps were made on the pinned engine; on another one they warn (once per map).
    # Here that is the point: the same map on both engines isolates the engine.
    warnings.simplefilter("ignore", EngineMismatchWarning)
    t0 = time.perf_counter()
    rows: dict[str, float] = {}
    def preset(name):
        p = get_preset(name)
        if timestep is None:
            return p
        return dataclasses.replace(p, numerics=dataclasses.replace(p.numerics, timestep=timestep))

    nominal = build_model(preset("nominal"))
    as_built = build_model(preset("as-built"))

    s = _steps(nominal, [DriveSetting.single(Axis.X, 350, 90),
                         DriveSetting.single(Axis.THETA, 600, 150)])
    rows["step x 350 Hz 90 V, um"] = s[0] * 1e6
    rows["step theta 600 Hz 150 V, mrad"] = s[1] * 1e3
    fs = (50.0, 100.0, 200.0)
    # The reference test's timing (tests/validation/test_reference.py::MUJOCO_TIMING).
    got = measure(nominal, [DriveSetting.single(Axis.X, f, 150.0) for f in fs],
                  timing=Timing(soft_start=0.03, settle=0.03, window=0.03), nthread=2)
    for f, step in zip(fs, got.step_per_cycle, strict=True):
        exact = ref.simulate(get_preset("nominal"), "x", f, 150.0, settle_rtol=1e-3)
        rows[f"step x {f:g} Hz 150 V / exact Coulomb - 1, %"] = (
            step / exact.step_per_cycle - 1) * 100

    top = measure(nominal, [DriveSetting.single(Axis.X, 1400.0, 150.0)], nthread=1)
    ideal = nominal.preset.robot.stroke * 1400.0
    rows["top speed x 1.4 kHz 150 V, mm/s"] = top.velocity[0, 0] * 1e3
    rows["top speed / ideal stroke*f"] = top.velocity[0, 0] / ideal

    amps = (1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50, 75, 100, 125, 150)
    if quick:
        amps = (2, 4, 6, 8, 10, 15, 20, 150)
    rows["zero-step amplitude (x 500 Hz), V"] = amplitude_sweep(
        nominal, Axis.X, amps, 500.0, nthread=2).threshold

    fx, fy, a = AXES_POINT
    cmd = {"x": {Axis.X: AxisCommand.stepping(fx, a, 1)},
           "y": {Axis.Y: AxisCommand.stepping(fy, a, 1)},
           "xy": {Axis.X: AxisCommand.stepping(fx, a, 1), Axis.Y: AxisCommand.stepping(fy, a, 1)}}
    vx, vy, vxy = measure(as_built, list(cmd.values()), nthread=2).velocity * LEVER
    cross_x = np.linalg.norm(vx[1:]) / abs(vx[0])
    cross_y = np.linalg.norm(vy[[0, 2]]) / abs(vy[1])
    mixed = np.linalg.norm(vxy - (vx + vy)) / np.linalg.norm(vx + vy)
    rows["test point: favoured cross error x, %"] = cross_x * 100
    rows["test point: favoured cross error y, %"] = cross_y * 100
    rows["test point: mixed superposition error, %"] = mixed * 100
    rows["claim: mixed > favoured at the test point"] = float(mixed > max(cross_x, cross_y))

    imap = InverseMap.for_model(as_built if timestep is None else build_model("as-built"))
    em = measure_errormap(as_built, imap, "xy", 5, nthread=2)
    req, err = em.requested.reshape(-1, 3), em.error.reshape(-1, 3)
    size = np.linalg.norm(req * LEVER, axis=1)
    rel = np.linalg.norm(err * LEVER, axis=1) / np.where(size > 0, size, np.nan)
    on_axis = (np.count_nonzero(req[:, :2], axis=1) == 1)
    mixed_pts = (np.count_nonzero(req[:, :2], axis=1) == 2)
    rows["5x5 xy map: favoured mean |e|/|u|, %"] = float(np.mean(rel[on_axis])) * 100
    rows["5x5 xy map: mixed mean |e|/|u|, %"] = float(np.mean(rel[mixed_pts])) * 100
    rows["claim: mixed > favoured on the 5x5 map"] = float(
        np.mean(rel[mixed_pts]) > np.mean(rel[on_axis]))

    if not quick:
        from stickslip_mj.closed_loop.episodes import CONTROLLERS, run_physics
        from stickslip_mj.closed_loop.scenario import load_scenario

        runs = run_physics(load_scenario("paper_sim"), CONTROLLERS,
                           preset="as-built", nthread=2)
        for r in runs:
            t = r.summary()["time_to_100um_s"]
            rows[f"Section IV {r.label}: time to 100 um, s"] = np.nan if t is None else t
        times = [rows[f"Section IV {k}: time to 100 um, s"] for k in CONTROLLERS]
        rows["claim: whole-space reaches 100 um first"] = float(times[1] < times[0])
    return dict(engine=engine.versions(), quick=quick, wall_s=time.perf_counter() - t0,
                rows=rows)


def _run_in(python: str, quick: bool) -> dict:
    """Measure in another interpreter (its own venv and engine) and read its JSON."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "drift.json"
        cmd = [python, __file__, "--out", str(out)] + (["--quick"] if quick else [])
        print(f"measuring with {python} ...", file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True, env=dict(os.environ, MUJOCO_GL="egl"))
        return json.loads(out.read_text())


def table(runs: list[dict]) -> str:
    """The side-by-side table: one column per engine, the relative change of the last."""
    names = list(runs[0]["rows"])
    for r in runs[1:]:
        names += [n for n in r["rows"] if n not in names]
    head = [f"mujoco {r['engine']['mujoco']}" for r in runs]
    lines = [f"{'quantity':<48s} | " + " | ".join(f"{h:>13s}" for h in head)
             + (" | change" if len(runs) == 2 else "")]
    lines.append("-" * len(lines[0]))
    for n in names:
        vals = [r["rows"].get(n) for r in runs]
        cells = []
        for v in vals:
            if v is None:
                cells.append(f"{'-':>13s}")
            elif n.startswith("claim"):
                cells.append(f"{('yes' if v else 'no'):>13s}")
            else:
                cells.append(f"{v:13.4g}")
        change = ""
        if len(runs) == 2 and None not in vals:
            a, b = vals
            if n.startswith("claim"):
                change = "same" if a == b else "FLIPS"
            elif "%" in n.split(",")[-1]:
                change = f"{b - a:+.2f} points"
            elif a:
                change = f"{(b / a - 1) * 100:+.2f}%"
        lines.append(f"{n:<48s} | " + " | ".join(cells) + (f" | {change}" if change else ""))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer amplitudes, no Section IV")
    ap.add_argument("--out", type=pathlib.Path, help="write this engine's run as JSON")
    ap.add_argument("--python", action="append", default=[], metavar="PYTHON",
                    help="measure with this interpreter (its venv's engine); give two")
    ap.add_argument("--compare", nargs="+", type=pathlib.Path, metavar="FILE.json",
                    help="print the table of saved runs")
    args = ap.parse_args()
    if args.compare:
        runs = [json.loads(p.read_text()) for p in args.compare]
    elif args.python:
        runs = [_run_in(p, args.quick) for p in args.python]
    else:
        runs = [measure_here(args.quick)]
    if args.out and not args.compare and not args.python:
        tmp = args.out.with_name(f".{args.out.name}.tmp")
        tmp.write_text(json.dumps(runs[0], indent=1))
        os.replace(tmp, args.out)
    for r in runs:
        e = r["engine"]
        print(f"mujoco {e['mujoco']}, numpy {e['numpy']}, scipy {e['scipy']}: "
              f"{r['wall_s']:.0f} s{' (quick)' if r['quick'] else ''}")
    print(table(runs))


if __name__ == "__main__":
    main()
