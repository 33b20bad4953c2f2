"""The claims about the emergent error (docs/claims.md), with the spread they have.

A claim about emergent physics is a property of the robot only where it survives the numerical
settings, the engine version and a second engine. This script measures the headline numbers of
``benchmarks/engine_drift.py`` (quick form: the regular steps, the top speed, the zero-step
amplitude, the favoured and mixed errors at the test's point and on a 5 x 5 xy map) at three
timesteps of the convergence study (1, 2 and 4 us: the default and a factor of two each way), and
sets beside them any saved runs of other engine versions (``engine_drift.py --out``) and of Drake
(``benchmarks/cross_engine.py --json``). For each claim it prints the value in every column, its
range, and whether its sign holds in all of them; the suite asserts only the claims that hold.

Drake builds the nominal robot only (it refuses a centre-of-mass offset), so the map claim is
also measured on the nominal robot in every MuJoCo column (``nominal 5x5 xy map`` rows) and the
Drake column (``--drake``) holds the rows it can: the regular steps, the top speed, the
zero-step amplitude and the nominal map. ``--from`` reads columns measured before and fills in
only the rows they lack.

    python benchmarks/claims_spread.py [--timesteps 1e-6 2e-6 4e-6] [--engine RUN.json ...]
                                       [--drake] [--from SPREAD.json] [--out SPREAD.json]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from engine_drift import measure_here  # noqa: E402

# The claims, each a row of engine_drift's table read as a statement that is true or false.
CLAIMS = (
    ("mixed > favoured at the test point", "claim: mixed > favoured at the test point"),
    ("mixed > favoured on the 5x5 map", "claim: mixed > favoured on the 5x5 map"),
    ("mixed > favoured, nominal 5x5 map", "claim: mixed > favoured on the nominal 5x5 map"),
    ("top speed > ideal stroke*f", "claim: top speed > ideal stroke*f"),
)
ONSET_F = (50, 100, 200, 350, 500, 600, 700, 800, 1000, 1200, 1400)  # cross_engine.py's grid, Hz
ONSET_FIRST = "rocking onset x 150 V, first, Hz"
ONSET_SUSTAINED = "rocking onset x 150 V, sustained, Hz"
NOMINAL_FAVOURED = "nominal 5x5 xy map: favoured mean |e|/|u|, %"
NOMINAL_MIXED = "nominal 5x5 xy map: mixed mean |e|/|u|, %"
QUICK_AMPLITUDES = (2, 4, 6, 8, 10, 15, 20, 150)  # engine_drift.py --quick's, V
# The numbers whose spread docs/claims.md states.
NUMBERS = (
    "step x 350 Hz 90 V, um",
    "step theta 600 Hz 150 V, mrad",
    "top speed x 1.4 kHz 150 V, mm/s",
    "top speed / ideal stroke*f",
    "zero-step amplitude (x 500 Hz), V",
    "test point: favoured cross error x, %",
    "test point: favoured cross error y, %",
    "test point: mixed superposition error, %",
    "5x5 xy map: favoured mean |e|/|u|, %",
    "5x5 xy map: mixed mean |e|/|u|, %",
    NOMINAL_FAVOURED,
    NOMINAL_MIXED,
    ONSET_FIRST,
    ONSET_SUSTAINED,
)


def onset_rows(timestep: float | None = None, robot=None) -> dict[str, float]:
    """The rocking onset of the nominal robot, x at 150 V (validation.cross_engine's rule).

    On MuJoCo at ``timestep`` (s), or on a Drake ``robot``. Needs the ``[validate]`` extra
    (the rule lives beside the Drake model); without it the rows are left out.
    """
    import dataclasses

    from stickslip_mj.core.errors import UserError
    from stickslip_mj.physics.drive import Axis
    from stickslip_mj.physics.model import build_model
    from stickslip_mj.physics.params import get_preset

    try:
        from stickslip_mj.validation import cross_engine as ce
    except UserError as exc:
        print(f"no rocking onset: {exc}", file=sys.stderr)
        return {}
    points = [ce.DrivePoint(Axis.X, f, 150) for f in ONSET_F]
    if robot is not None:
        res = ce.measure_drake(robot, points)
    else:
        p = get_preset("nominal")
        if timestep is not None:
            p = dataclasses.replace(p, numerics=dataclasses.replace(p.numerics,
                                                                    timestep=timestep))
        res = ce.measure_mujoco(build_model(p), points, nthread=2)
    first, sustained = ce.onset(res)
    return {ONSET_FIRST: first, ONSET_SUSTAINED: sustained}


def nominal_map_rows(timestep: float | None = None, measurer=None) -> dict[str, float]:
    """The 5 x 5 xy map's favoured and mixed mean |e| / |u| on the nominal robot.

    The shipped nominal inverse map drives it; ``measurer`` is another engine's stand-in for
    ``maps.measure.measure`` (Drake's), ``timestep`` MuJoCo's (s).
    """
    import dataclasses

    from stickslip_mj.maps.calibration import InverseMap
    from stickslip_mj.maps.errormap import measure_requests, plane_requests
    from stickslip_mj.physics.model import build_model
    from stickslip_mj.physics.params import get_preset
    from stickslip_mj.validation.contrast import map_contrast

    base = build_model("nominal")
    built = base
    if timestep is not None:
        p = get_preset("nominal")
        built = build_model(dataclasses.replace(
            p, numerics=dataclasses.replace(p.numerics, timestep=timestep)))
    inv = InverseMap.for_model(base)
    _, _, req = plane_requests(inv, "xy", 5)
    flat = req.reshape(-1, 3)
    kw = {"nthread": 2} if measurer is None else {"measurer": measurer}
    perf = measure_requests(built, inv, flat, **kw).velocity
    c = map_contrast("", flat, perf, 0.01)
    return {NOMINAL_FAVOURED: c.favoured_mean * 100, NOMINAL_MIXED: c.mixed_mean * 100,
            "claim: mixed > favoured on the nominal 5x5 map": float(c.mixed_mean
                                                                    > c.favoured_mean)}


def drake_column() -> dict:
    """The rows Drake can measure (nominal robot), as engine_drift's ``measure_here`` names them."""
    import time

    from stickslip_mj.maps.locomotion import DriveSetting, amplitude_sweep
    from stickslip_mj.maps.measure import Timing
    from stickslip_mj.physics.drive import Axis
    from stickslip_mj.validation import cross_engine as ce
    from stickslip_mj.validation import drake_model

    t0 = time.perf_counter()
    robot = drake_model.build("nominal")
    run = ce.drake_measurer(robot)
    s = run(None, [DriveSetting.single(Axis.X, 350, 90), DriveSetting.single(Axis.THETA, 600, 150),
                   DriveSetting.single(Axis.X, 1400.0, 150.0)])
    ideal = robot.preset.robot.stroke * 1400.0
    rows = {"step x 350 Hz 90 V, um": s.step_per_cycle[0] * 1e6,
            "step theta 600 Hz 150 V, mrad": s.step_per_cycle[1] * 1e3,
            "top speed x 1.4 kHz 150 V, mm/s": s.velocity[2, 0] * 1e3,
            "top speed / ideal stroke*f": s.velocity[2, 0] / ideal}
    rows["zero-step amplitude (x 500 Hz), V"] = amplitude_sweep(
        None, Axis.X, QUICK_AMPLITUDES, 500.0, timing=Timing(), measurer=run).threshold
    rows.update(nominal_map_rows(measurer=run))
    rows.update(onset_rows(robot=robot))
    return dict(engine={"drake": drake_model.drake_version()}, quick=True,
                wall_s=time.perf_counter() - t0, rows=rows)


def complete(column: dict, timestep: float | None, *, fill: bool = True) -> dict:
    """A MuJoCo column with its derived claims and (``fill``) the nominal map rows it lacks.

    A column of another engine version is not filled here: this interpreter's engine is not
    its engine (measure it with that venv's python and ``--from``).
    """
    rows = column["rows"]
    if "top speed / ideal stroke*f" in rows:
        rows["claim: top speed > ideal stroke*f"] = float(rows["top speed / ideal stroke*f"] > 1)
    if fill and NOMINAL_MIXED not in rows:
        rows.update(nominal_map_rows(timestep))
    if fill and ONSET_SUSTAINED not in rows:
        rows.update(onset_rows(timestep))
    return column


def table(columns: dict[str, dict]) -> str:
    """One row per number and claim, one column per setting, then the range."""
    names = list(columns)
    head = f"{'quantity':<46s} | " + " | ".join(f"{n:>12s}" for n in names) + " | spread"
    lines = [head, "-" * len(head)]
    for row in NUMBERS:
        vals = [columns[n]["rows"].get(row) for n in names]
        got = [v for v in vals if v is not None]
        cells = " | ".join(f"{'-':>12s}" if v is None else f"{v:12.4g}" for v in vals)
        spread = ""
        if len(got) > 1 and min(got) != 0:
            spread = f"{min(got):.4g}-{max(got):.4g} ({(max(got) / min(got) - 1) * 100:.1f}%)"
        lines.append(f"{row:<46s} | {cells} | {spread}")
    for label, row in CLAIMS:
        vals = [columns[n]["rows"].get(row) for n in names]
        got = {bool(v) for v in vals if v is not None}
        cells = " | ".join(f"{'-':>12s}" if v is None else f"{('yes' if v else 'no'):>12s}"
                           for v in vals)
        verdict = "holds" if got == {True} else ("never" if got == {False} else "FLIPS")
        lines.append(f"{'claim: ' + label:<46s} | {cells} | {verdict}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=float, nargs="*", default=[1e-6, 2e-6, 4e-6])
    ap.add_argument("--engine", type=pathlib.Path, nargs="*", default=[],
                    help="saved engine_drift.py --out runs of other engine versions")
    ap.add_argument("--drake", action="store_true",
                    help="add Drake's column (the [validate] extra)")
    ap.add_argument("--from", dest="start", type=pathlib.Path,
                    help="columns measured before (this script's --out)")
    ap.add_argument("--out", type=pathlib.Path, help="write every column as JSON")
    args = ap.parse_args()
    columns: dict[str, dict] = json.loads(args.start.read_text()) if args.start else {}
    for dt in args.timesteps:
        name = f"dt {dt * 1e6:g} us"
        print(f"measuring at dt = {dt * 1e6:g} us ...", file=sys.stderr, flush=True)
        columns[name] = complete(columns.get(name) or measure_here(quick=True, timestep=dt), dt)
    for path in args.engine:
        run = json.loads(path.read_text())
        name = f"mujoco {run['engine']['mujoco']}"
        columns[name] = complete(columns.get(name) or run, None, fill=False)
    if args.drake and "drake" not in columns:
        print("measuring on Drake ...", file=sys.stderr, flush=True)
        columns["drake"] = drake_column()
    if "drake" in columns:
        rows = columns["drake"]["rows"]
        rows["claim: top speed > ideal stroke*f"] = float(rows["top speed / ideal stroke*f"] > 1)
    print(table(columns))
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(columns, indent=1, default=float))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
