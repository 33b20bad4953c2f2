"""``stickslip navigate``: steer the robot through a scenario with a navigation-function law."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from controllers import (
    CONTROLLERS,
    KinematicResult,
    MultiKinematicResult,
    NavigationCheck,
    Scenario,
    ScenarioError,
    simulate,
    simulate_multi,
)
from controllers.directions import PHYSICS
from controllers.kinematic import step_count
from stickslip_mj.cli import _args
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.outputs import check_finite, json_text, output_set, pause
from stickslip_mj.physics.params import PRESET_NAMES

DEFAULT_OUT = Path("stickslip-out") / "navigate"


def _run_kinematic(scenario: Scenario, controller: str, seed: int, **_: Any
                   ) -> KinematicResult | MultiKinematicResult:
    """The paper's kinematic simulation (models 1 and 2) with the Section IV error model.

    One robot: :func:`controllers.simulate`; a team: :func:`controllers.simulate_multi`, each
    robot with the error, under one central law. ``directions = "physics"`` (one robot) is the
    favoured set of the scenario's physics preset's shipped whole-space map
    (stickslip_mj.maps.whole_space).
    """
    nav, _ = scenario.checked_navigation()
    physics_set = None
    if controller == "favoured" and scenario.controller.directions == PHYSICS:
        from stickslip_mj.maps.whole_space import shipped_favoured_set
        from stickslip_mj.physics.model import build_model

        physics_set = shipped_favoured_set(build_model(scenario.physics.preset)).half_directions()
    law = scenario.make_controller(controller, nav, physics_directions=physics_set)
    timing = dict(dt=scenario.controller.dt, t_end=scenario.simulation.t_end, seed=seed)
    if scenario.is_team:
        return simulate_multi(nav, law, scenario.error_model(), q0=scenario.starts, **timing)
    return simulate(scenario.world, nav, law, scenario.error_model(), q0=scenario.start,
                    **timing)


def _run_physics(scenario: Scenario, controller: str, seed: int, *, preset: str | None = None,
                 t_end: float | None = None, json_out: bool = False):
    """The closed loop on the MuJoCo model (stickslip_mj.closed_loop.episodes.run_physics).

    One robot runs in its own model, a team in one scene (stickslip_mj.closed_loop.team).
    """
    from stickslip_mj.closed_loop.episodes import run_physics
    from stickslip_mj.core.progress import Progress

    what = f"{scenario.n_robots} robots" if scenario.is_team else None
    with Progress(", ".join(x for x in (f"physics {controller}", what) if x),
                  enabled=not json_out) as progress:
        (res,) = run_physics(scenario, [controller], preset=preset, t_end=t_end, seed=seed,
                             progress=progress)
    return res


# Model name -> runner(scenario, controller, seed, preset=, t_end=, json_out=) returning the
# result the log and figures read (one robot's or a team's, with summary()).
MODELS: dict[str, Callable[..., Any]] = {
    "kinematic": _run_kinematic,
    "physics": _run_physics,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``navigate`` parser and set ``func=run``."""
    p = subparsers.add_parser(
        "navigate",
        help="steer the robot to a goal with a navigation function",
        description="Simulate a scenario (TOML, see docs/navigation.md) under the favoured-"
        "direction or whole-space law; write the trajectory (.npz) and figures 5-7. A scenario "
        "of several robots ([[robots]]) runs them under one central law, on either model (on "
        "the physics all in one MuJoCo scene).",
    )
    p.add_argument("--model", choices=sorted(MODELS), default="kinematic")
    p.add_argument("--controller", choices=CONTROLLERS, default="favoured")
    p.add_argument("--scenario", required=True, type=_args.path_arg, help="scenario TOML file")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    p.add_argument("--out", type=_args.path_arg, default=DEFAULT_OUT,
                   help=f"output dir ({DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-figures", action="store_true",
                   help="write the trajectory and summary only, no figures")
    p.add_argument("--preset", choices=PRESET_NAMES, default=None,
                   help="physics only: robot preset (default: the scenario's [physics] preset)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="simulated time (default: the scenario's [physics] t_end, or its "
                        "[simulation] t_end for the kinematic model)")
    p.set_defaults(func=run)


def _write_npz(path: Path, arrays: dict[str, np.ndarray], summary: dict[str, Any], *,
               team: bool = False) -> None:
    """Write a kinematic run's log through its schema (closed_loop.logs, atomically)."""
    from stickslip_mj.closed_loop.logs import write_kinematic_log

    write_kinematic_log(path, arrays, summary, team=team)


def _write_figures(scenario: Scenario, label: str, res: Any, out: Path) -> list[Path]:
    from stickslip_mj.figures.navigation import multi_navigation_figures, navigation_figures

    figs = multi_navigation_figures(scenario.world, res, label) if scenario.is_team else \
        navigation_figures(scenario.world, {label: res})
    return _save_figures(figs, label, out)


def _save_figures(figs: dict[str, Any], label: str, out: Path) -> list[Path]:
    from stickslip_mj.figures.plots import save_figure

    paths = []
    for name, fig in figs.items():
        paths.append(save_figure(fig, out / f"{name}_{label}.png", dpi=120))
        pause("figure")
    return paths


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; bad input raises :class:`UserError` (or ScenarioError)."""
    out = _args.output_dir("--out", args.out)
    if args.seed is not None:
        _args.seed("--seed", args.seed)
    if args.t_end is not None:
        _args.number("--t-end", args.t_end, low=0.0, low_open=True, unit="s")
    scenario = load_scenario(args.scenario, teams=True)
    if args.model == "kinematic":
        scenario = _kinematic_options(args, scenario)
    seed = scenario.simulation.seed if args.seed is None else args.seed
    verdict = _checked(scenario, args.controller)
    preset = args.preset
    if args.model == "physics":
        preset = _physics_preset(args.preset, scenario)
        _args.physics_run("--t-end", args.t_end, scenario, preset=preset,
                          runs=scenario.n_robots)
    pause("loaded")
    res = MODELS[args.model](scenario, args.controller, seed, preset=preset, t_end=args.t_end,
                             json_out=args.json)
    numbers = res.summary()
    check_finite(numbers)
    stem = f"{scenario.name}_{args.model}_{args.controller}"
    label = f"{args.model}_{args.controller}"
    with output_set(out) as stage:
        pause("simulated")
        npz = _write_log(args.model, scenario, res, stage, stem)
        pause("trajectory")
        figs = [] if args.no_figures else _write_figures(scenario, label, res, stage)
        summary = _summary(args, numbers, seed, out / npz.name, out, figs, verdict)
        text = json_text(summary)
        pause("commit")
    if args.json:
        print(text)
    else:
        print(_line(args, scenario, res, numbers))
        print(f"wrote {out / npz.name} and {len(figs)} figures in {out}")
    return 0


def _physics_preset(flag: str | None, scenario: Scenario) -> str | None:
    """``--preset`` (one robot), or a lone ``[[robots]]`` table's own preset; None: the scenario's.

    Raises:
        UserError: ``--preset`` with several robots, or a lone robot's build seed.
    """
    if scenario.is_team:
        if flag is not None:
            raise UserError("--preset is not accepted with several robots; give each "
                            "robot's preset in its [[robots]] table")
        return None
    (own,) = scenario.robot_physics
    if own.seed is not None:
        raise UserError("robots[0].seed: a lone robot's build seed is calibrated by stickslip "
                        "study, not here; leave seed out or give several robots")
    return flag if flag is not None or own.preset == scenario.physics.preset else own.preset


def _write_log(model: str, scenario: Scenario, res: Any, stage: Path, stem: str) -> Path:
    """The run's log under ``stage``: the physics' trajectories, or the kinematic schema."""
    npz = stage / f"{stem}.npz"
    if model == "physics" and scenario.is_team:
        from stickslip_mj.closed_loop.team import save_team

        save_team(res, stage, stem)
    elif model == "physics":
        from stickslip_mj.closed_loop.episodes import save_result

        npz, _ = save_result(res, stage, stem)
    elif scenario.is_team:
        _write_npz(npz, {
            "t": res.t, "q": res.pose, "u": res.u, "error": res.error,
            "direction": res.direction, "distance": res.distance,
            "clearance": res.clearance, "pairwise_clearance": res.pairwise_clearance,
            "pairs": res.pairs, "goal": scenario.goals,
            "radius": scenario.world.radius_array,
        }, res.summary(), team=True)
    else:
        _write_npz(npz, {
            "t": res.t, "q": res.pose, "u": res.u, "error": res.error,
            "direction": res.direction, "distance": res.distance,
            "clearance": res.clearance, "goal": scenario.goal,
        }, res.summary())
    return npz


def _line(args: argparse.Namespace, scenario: Scenario, res: Any, numbers: dict) -> str:
    """The one line a run prints without --json."""
    head = f"{args.controller} ({args.model}) on {scenario.name}: "
    if not scenario.is_team:
        t100 = numbers["time_to_100um_s"]
        return (head + f"final distance {res.final_distance_m:.3g} m, min clearance "
                f"{res.min_clearance_m * 1e3:.3g} mm, within 100 um at "
                f"{'never' if t100 is None else f'{t100:.3g} s'}, "
                f"{'COLLIDED' if res.collided else 'no collision'}")
    robots = numbers["robots"]
    arrived = sum(r["time_to_100um_s"] is not None for r in robots)
    gap = res.min_pairwise_clearance_m
    return (head + f"{arrived} of {res.n_robots} robots within 100 um, largest final distance "
            f"{max(r['final_distance_m'] for r in robots):.3g} m, "
            f"closest pair {'n/a' if gap is None else f'{gap * 1e3:.3g} mm'}, "
            f"{'COLLIDED' if res.any_collided else 'no collision'}")


def _kinematic_options(args: argparse.Namespace, scenario: Any) -> Any:
    """``--t-end`` on the kinematic model: the run's duration; ``--preset`` does not apply."""
    if args.preset is not None:
        raise UserError(f"--preset {args.preset} does not apply to --model kinematic, which has "
                        f"no physics robot; leave it out or give --model physics")
    if args.t_end is None:
        return scenario
    dt = scenario.controller.dt
    try:
        periods = step_count(dt, args.t_end, dt_name="controller.dt", t_end_name="--t-end")
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    if periods < 1:
        raise UserError(f"--t-end {args.t_end:g} s is shorter than one control period, "
                        f"controller.dt = {dt:g} s")
    return dataclasses.replace(scenario, simulation=dataclasses.replace(
        scenario.simulation, t_end=float(args.t_end)))


def _summary(args: argparse.Namespace, numbers: dict, seed: int, trajectory: Path, out: Path,
             figs: list[Path], verdict: NavigationCheck) -> dict[str, Any]:
    """The summary a run prints and writes: what was run, its numbers, where the files are."""
    return {"scenario": str(args.scenario), "model": args.model, "controller": args.controller,
            **numbers, "seed": seed, "navigation": verdict.summary(),
            "trajectory": str(trajectory), "figures": [str(out / f.name) for f in figs]}


def _checked(scenario: Scenario, controller: str) -> NavigationCheck:
    """Check the navigation function before anything is built or moves (a bad k: UserError).

    A start where the law requests under 1 % of u_max is reported on stderr, one line.
    """
    try:
        _, verdict = scenario.checked_navigation()
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    note = verdict.notice(controller)
    if note is not None:
        print(note, file=sys.stderr)
    return verdict
