"""``stickslip drive``: open-loop drive along one favoured axis; prints the mean motion."""

from __future__ import annotations

import argparse
import math

from stickslip_mj.cli import _args
from stickslip_mj.core.outputs import json_text, writing
from stickslip_mj.core.progress import Progress
from stickslip_mj.maps.measure import Timing, steady_motion
from stickslip_mj.physics.drive import Axis, AxisCommand, validate_stepping
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import DEFAULT_PRESET, PRESET_NAMES, get_preset, override
from stickslip_mj.physics.sim import run_open_loop

# The defaults are the steady-motion measurement's own (stickslip_mj.maps.measure.Timing).
SOFT_START, SETTLE = Timing().soft_start, Timing().settle


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``drive`` subcommand."""
    p = sub.add_parser("drive", help="open-loop drive along one axis",
                       description="Drive the robot open-loop with a sawtooth on one favoured "
                                   "axis and print the mean body velocity and step per cycle "
                                   "(measured after the soft start).")
    p.add_argument("--axis", required=True, choices=[a.value for a in Axis])
    p.add_argument("--direction", default="+", choices=["+", "-"])
    p.add_argument("--frequency", required=True, type=float, metavar="HZ")
    p.add_argument("--amplitude", required=True, type=float, metavar="VOLTS",
                   help="sawtooth peak voltage (rated: 150 V)")
    p.add_argument("--duration", required=True, type=float, metavar="S",
                   help="simulated time measured after the soft start and settling")
    p.add_argument("--soft-start", type=float, default=SOFT_START, metavar="S",
                   help=f"amplitude and frequency ramp before the measurement (default "
                        f"{SOFT_START} s)")
    p.add_argument("--settle", type=float, default=SETTLE, metavar="S",
                   help=f"time after the soft start for the body to reach its steady speed, "
                        f"not measured (default {SETTLE} s)")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=PRESET_NAMES)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="change one physical or numerical value of the preset, e.g. "
                        "robot.contact.restitution=0.9 or robot.tube.quality_factor=30 "
                        "(repeatable; the names are those of stickslip_mj.physics.params)")
    p.add_argument("--contacts", action="store_true", help="record foot contact forces")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE.npz", help="save the trajectory")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the drive and print its summary; every argument is checked before it runs."""
    if args.out is not None:
        _args.output_file("--out", args.out, suffix=".npz")
    _args.number("--duration", args.duration, low=0.0, low_open=True, unit="s")
    for name in ("soft_start", "settle"):
        _args.number(f"--{name.replace('_', '-')}", getattr(args, name), low=0.0, unit="s")
    preset = get_preset(args.preset)
    for assignment in args.set:
        preset = override(preset, assignment)
    built = build_model(preset)
    robot = built.preset.robot
    _args.drive_frequency("--frequency", args.frequency, timestep=built.model.opt.timestep,
                          duration=args.duration)
    validate_stepping(args.frequency, args.amplitude, rated_voltage=robot.tube.rated_voltage,
                      amplifier=built.preset.amplifier)
    axis = Axis(args.axis)
    direction = 1 if args.direction == "+" else -1
    cmd = {axis: AxisCommand.stepping(args.frequency, args.amplitude, direction)}
    timing = Timing(soft_start=args.soft_start, settle=args.settle, window=args.duration)
    with Progress("drive", enabled=not args.json) as progress:
        (traj,) = run_open_loop(built, cmd, timing.duration, soft_start=timing.soft_start,
                                contacts=args.contacts, progress=progress)
    traj = type(traj)(**{**traj.__dict__, "meta": dict(
        traj.meta, axis=axis.value, direction=direction, frequency=args.frequency,
        amplitude=args.amplitude)})
    measured = steady_motion([cmd], [traj], timing)
    vb, vw = measured.velocity[0], measured.velocity_world[0]
    f = args.frequency
    step = float(measured.step_per_cycle[0])
    step = 0.0 if math.isnan(step) else step  # 0 Hz or 0 V: the axis does not step
    step_m = step * robot.leg_radius if axis is Axis.THETA else step
    summary = dict(
        axis=axis.value, direction=args.direction, frequency_hz=f, amplitude_v=args.amplitude,
        preset=args.preset, overrides=list(args.set), duration_s=args.duration,
        soft_start_s=args.soft_start,
        settle_s=args.settle,
        velocity_world=[float(v) for v in vw], velocity_body=[float(v) for v in vb],
        step_per_cycle_m=float(step_m),
        step_per_cycle_rad=float(step) if axis is Axis.THETA else None,
        max_lift_m=float(measured.max_lift[0]),
        trajectory=args.out,
    )
    text = json_text(summary)  # a non-finite result is a SimulationError, before any file
    if args.out:
        with writing(args.out):
            traj.save(args.out)
    if args.json:
        print(text)
    else:
        unit = "rad" if axis is Axis.THETA else "m"
        print(f"preset {args.preset}: {axis.value}{args.direction} at {f:g} Hz, "
              f"{args.amplitude:g} V, {args.duration:g} s after a {args.soft_start:g} s soft start "
              f"and {args.settle:g} s settling")
        print(f"  mean body velocity  ux = {vb[0] * 1e3:+.4f} mm/s, uy = {vb[1] * 1e3:+.4f} mm/s,"
              f" omega = {vb[2]:+.5f} rad/s")
        print(f"  mean world velocity vx = {vw[0] * 1e3:+.4f} mm/s, vy = {vw[1] * 1e3:+.4f} mm/s")
        print(f"  mean step per cycle {step:+.4g} {unit}"
              + (f" ({step_m * 1e6:+.3f} um at the feet)" if axis is Axis.THETA else
                 f" ({step * 1e6:+.3f} um)"))
        if args.out:
            print(f"  trajectory written to {args.out}")
    return 0
