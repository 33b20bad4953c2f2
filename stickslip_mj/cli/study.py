"""``stickslip study``: the control laws on many as-built robots (build seeds 0..S-1)."""

from __future__ import annotations

import argparse
import csv
import io
import math
from pathlib import Path

from controllers import CONTROLLERS
from stickslip_mj.apps.study import (
    DEFAULT_ROBOTS,
    StudyResult,
    run_study,
    simulated,
    study_settings,
)
from stickslip_mj.cli import _args, _cost, _sweep
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.core import engine
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.outputs import json_text, output_set
from stickslip_mj.core.progress import Progress
from stickslip_mj.figures.plots import save_figure
from stickslip_mj.figures.study import plot_study
from stickslip_mj.maps.calibration import DEFAULT_GRID

DEFAULT_OUT = Path("stickslip-out") / "study"
MAX_ROBOTS = 10_000


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand."""
    p = sub.add_parser("study", help="robustness study of the laws over many as-built robots",
                       description="For each build seed 0..S-1: calibrate the robot, measure "
                                   "(3)-(4) (u_max, c) and run Section IV of the scenario on "
                                   "the physics with every law; write DIR/study.json (per-robot "
                                   "rows and a summary), DIR/study.csv and DIR/study.png.")
    p.add_argument("--robots", type=int, default=DEFAULT_ROBOTS, metavar="S",
                   help=f"build seeds 0..S-1 (default {DEFAULT_ROBOTS})")
    p.add_argument("--scenario", default="paper_sim",
                   help="shipped scenario name or TOML file (default paper_sim)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="simulated time of each episode (default and most: the scenario's "
                        "[physics] t_end)")
    p.add_argument("--grid", type=int, default=DEFAULT_GRID, metavar="N",
                   help=f"calibration frequencies per half-direction (default {DEFAULT_GRID})")
    _args.add_constraint_options(p)
    p.add_argument("--out", type=_args.path_arg, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--nthread", type=int, default=0,
                   help="threads of --scheduler threads (0: all cores)")
    _sweep.add_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check every argument, run the study, write and print it."""
    robots = _args.integer("--robots", args.robots, low=1, high=MAX_ROBOTS)
    _args.integer("--grid", args.grid, low=2, high=_args.MAX_CALIBRATION_GRID)
    _args.constraint_options(args)
    out = _args.output_dir("--out", args.out)
    scenario = load_scenario(args.scenario)
    if args.t_end is not None:
        _args.number("--t-end", args.t_end, low=scenario.physics.control_period,
                     high=scenario.physics.t_end, unit="s",
                     why="one control period to the scenario's [physics] t_end")
    _args.physics_run("--t-end", args.t_end, scenario, preset=None, runs=len(CONTROLLERS))
    sched = _sweep.scheduler(args)
    try:
        settings = study_settings(args.scenario, t_end=args.t_end, grid=args.grid,
                                  axis_points=args.axis_points, margin=args.margin)
    except UserError as exc:
        raise UserError(f"--scenario {args.scenario!r}: {exc}") from None
    runs = _cost.calibration_runs(args.grid) + _cost.axis_runs(args.axis_points)
    episodes = len(CONTROLLERS) * settings.t_end
    what = f"study of {robots} robots ({runs} runs and {episodes:g} s of closed loop each)"
    estimate = _cost.guard(what, robots * sum(simulated(settings)),
                           _cost.cores(sched, robots * (runs + len(CONTROLLERS))),
                           allow_long=args.allow_long,
                           fix="lower --robots, --grid, --axis-points or --t-end", quiet=args.json)
    with _sweep.sweeper(sched) as sweeper, \
            Progress(f"study of {robots} robots", enabled=not args.json) as progress:
        _cost.say(estimate)
        result = run_study(sweeper, range(robots), settings, progress=progress,
                           resume=_sweep.resume_dir(args))
    data = dict(result.as_dict(), engine=engine.versions())
    with output_set(out) as stage:
        (stage / "study.json").write_text(json_text(data, indent=1))
        (stage / "study.csv").write_text(_csv(result))
        save_figure(plot_study(result)["axes"][0].figure, stage / "study.png")
        files = [str(out / n) for n in ("study.json", "study.csv", "study.png")]
        text = json_text(dict(data, files=files))
    if args.json:
        print(text)
        return 0
    print(format_table(result))
    print(f"  written: {', '.join(files)}")
    return 0


def _csv(result: StudyResult) -> str:
    rows = result.table()
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _g(v: float | None, scale: float = 1.0, fmt: str = ".3g") -> str:
    return "-" if v is None or not math.isfinite(v) else format(v * scale, fmt)


def format_table(result: StudyResult) -> str:
    """The study as text: one line per robot, then the summary per law and per axis."""
    st = result.settings
    laws = result.laws
    head = (f"{'seed':>4}  {'u_max x':>7} {'y':>6} {'theta':>6}  {'sum c x':>7} {'y':>5} "
            f"{'theta':>5}  " + "  ".join(f"{law + ' t100 (s)':>20} {'final (nm)':>10}"
                                          for law in laws))
    lines = [f"study: {len(result.rows)} robots, scenario {st.scenario}, t_end {st.t_end:g} s, "
             f"calibration grid {st.grid}, {st.axis_points} speeds per half-direction",
             "  (u_max in mm/s, theta in rad/s; t100: first time within 100 um, '-' never; "
             "! collided)", head]
    for r in result.rows:
        cells = []
        for k in range(len(laws)):
            mark = "!" if r.collided[k] else " "
            cells.append(f"{_g(r.time_to_100um[k], 1, '.2f'):>19}{mark} "
                         f"{_g(r.final_distance[k], 1e9, '.3g'):>10}")
        lines.append(f"{r.seed:>4}  {_g(r.u_max[0], 1e3, '.2f'):>7} "
                     f"{_g(r.u_max[1], 1e3, '.2f'):>6} {_g(r.u_max[2], 1, '.3f'):>6}  "
                     f"{_g(r.c_sum[0], 1, '.2f'):>7} {_g(r.c_sum[1], 1, '.2f'):>5} "
                     f"{_g(r.c_sum[2], 1, '.2f'):>5}  " + "  ".join(cells))
    s = result.summary()
    for law, v in s["laws"].items():
        t, d = v["time_to_100um_s"], v["final_distance_m"]
        lines.append(f"  {law}: success {v['successes']}/{s['robots']} "
                     f"({100 * v['success_rate']:.0f}%); time to 100 um median "
                     f"{_g(t['median'], 1, '.2f')} s ({_g(t['min'], 1, '.2f')}-"
                     f"{_g(t['max'], 1, '.2f')}); final distance median "
                     f"{_g(d['median'], 1e9)} nm (max {_g(d['max'], 1e9)})")
    for a, v in s["axes"].items():
        scale, unit = (1.0, "rad/s") if a == "theta" else (1e3, "mm/s")
        u, c = v["u_max"], v["c_sum"]
        lines.append(f"  {a}: u_max median {_g(u['median'], scale)} {unit} "
                     f"({_g(u['min'], scale)}-{_g(u['max'], scale)}); sum c median "
                     f"{_g(c['median'], 1, '.2f')} (max {_g(c['max'], 1, '.2f')}); "
                     f"(3)-(4) hold on {v['exists']}/{s['robots']}")
    return "\n".join(lines)
