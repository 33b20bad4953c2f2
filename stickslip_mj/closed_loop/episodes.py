"""Scenario episodes on the physics model, from a scenario file to written results.

Builds the scene, the drive maps, the controllers and the feedback, runs the closed loop and
writes the results.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from controllers import Scenario, ScenarioError, a_for_period
from stickslip_mj.closed_loop.loop import LoopResult, LoopSettings, Sensing, run_closed_loop
from stickslip_mj.errors import UserError
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import DEFAULT_PRESET
from stickslip_mj.physics.trajectory import atomic_savez
from stickslip_mj.physics.world_scene import build_navigation_model

CONTROLLERS = ("favoured", "whole-space")
# The favoured law keeps its axis until another is this much better (controllers.laws): on the
# physics an axis change costs a start-up transient, and with h = 1 the law chatters between x
# and y every period where their gradient components are alike. (4) tightens to sum c < 1/h.
PHYSICS_HYSTERESIS = 1.5
# Near the goal both laws are linear with decay rate lambda = u_max H / a; held over a control
# period T the error is multiplied by (1 - lambda T) per period. With the calibrated u_max
# (28 mm/s) and the scenario's a = 1 /m, lambda T reached 1.5 on paper_sim and the robots locked
# into a period-2 oscillation of +-0.16 um about the goal (the drive's gain error of ~30% in
# scanning pushed it over 2). `a` is raised, for both laws alike, until lambda T <= this.
GOAL_DECAY_PER_PERIOD = 0.5


@dataclass(frozen=True)
class PhysicsSetup:
    """Everything a physics episode of a scenario is built from.

    Attributes:
        preset: robot preset name.
        u_max: favoured-direction limits, (3,), m/s, m/s, rad/s, and where they come from.
        u_max_source: "calibration" (constraint (3)-(4) of the shipped map) or "scenario".
        settings: loop timing.
    """

    preset: str
    u_max: np.ndarray
    u_max_source: str
    settings: LoopSettings


def physics_u_max(preset: str, scenario: Scenario) -> tuple[np.ndarray, str]:
    """u_max of the favoured law from the calibration's constraint (3)-(4).

    Falls back to the scenario's [controller] u_max where no constraint holds on every axis.
    """
    try:
        from stickslip_mj.maps.errormap import shipped_constraint
    except ImportError:
        return np.asarray(scenario.controller.u_max, float), "scenario"
    cons = shipped_constraint(preset)
    if cons is None or not np.all(cons.ok):
        return np.asarray(scenario.controller.u_max, float), "scenario"
    return np.asarray(cons.u_max, float), "calibration"


def setup_for(scenario: Scenario, *, preset: str | None = None,
              t_end: float | None = None) -> PhysicsSetup:
    """The physics setup of a scenario ([physics] table when present, else defaults)."""
    phys = getattr(scenario, "physics", None)
    preset = preset or (phys.preset if phys is not None else DEFAULT_PRESET)
    u_max, source = physics_u_max(preset, scenario)
    if phys is not None and np.any(np.isfinite(phys.u_max_cap)):
        u_max = np.minimum(u_max, np.asarray(phys.u_max_cap, float))
        source += " capped by [physics] u_max_cap"
    base = LoopSettings()
    settings = LoopSettings(
        control_period=phys.control_period if phys is not None else base.control_period,
        t_end=t_end if t_end is not None else (phys.t_end if phys is not None
                                               else scenario.simulation.t_end),
        record_every=phys.record_every if phys is not None else base.record_every)
    return PhysicsSetup(preset, u_max, source, settings)


def make_controllers(scenario: Scenario, kinds: Sequence[str], u_max: np.ndarray,
                     control_period: float = LoopSettings().control_period) -> list:
    """The scenario's controllers set up for the physics.

    With the physics u_max, an ``a`` that keeps the sampled loop monotone at the goal
    (GOAL_DECAY_PER_PERIOD), and the favoured law's hysteresis.
    """
    nav = scenario.navigation_function()
    u_max = np.asarray(u_max, float)
    a = max(scenario.controller.a,
            a_for_period(nav, u_max, control_period, target=GOAL_DECAY_PER_PERIOD))
    out = []
    for kind in kinds:
        c = scenario.make_controller(kind, nav)
        c = dataclasses.replace(c, u_max=u_max, a=a)
        if kind == "favoured":
            c = dataclasses.replace(c, hysteresis=max(PHYSICS_HYSTERESIS,
                                                      getattr(c, "hysteresis", 1.0)))
        out.append(c)
    return out


class FrictionLimitedPrediction:
    """A pose filter whose prediction follows the robot's speed-up, not the command's jump.

    Friction is the only horizontal force on the robot, so after a command raises the speed of
    an axis the body reaches it at most at mu*g (1.5 m/s^2: 19 ms to 28 mm/s, two control
    periods). A filter predicting with the commanded velocity runs ahead of the body after every
    axis switch of the favoured law (measured: 480 um between two camera frames) and then trusts
    that over the camera. Here each axis's predicted speed rises towards the request at most at
    mu*g (theta: mu*g / leg radius) and falls to it at once (a stopped sawtooth leaves the feet
    stuck, which stops the body within the 4.5 ms body-on-legs period).
    """

    def __init__(self, estimator, acceleration: float, leg_radius: float):
        self.estimator = estimator
        self.a_max = np.array([acceleration, acceleration, acceleration / leg_radius])
        self.v = np.zeros(3)

    def predict(self, u_body: np.ndarray, dt: float) -> None:
        """Advance with the friction-limited velocity for ``dt`` s (mean over the step)."""
        u = np.asarray(u_body, float)
        up = (u * self.v >= 0) & (np.abs(u) > np.abs(self.v))  # speeding up (from rest too)
        start = np.where(up, self.v, u)
        end = np.where(up, np.sign(u) * np.minimum(np.abs(u), np.abs(self.v) + self.a_max * dt),
                       u)
        # Mean speed over the step of a ramp from `start` to `end` that then holds.
        ramp = np.where(up & (self.a_max > 0), np.abs(end - start) / self.a_max, 0.0)
        mean = np.where(ramp > 0, (start + end) / 2 * ramp / dt + end * (1 - ramp / dt), end)
        self.estimator.predict(mean, dt)
        self.v = end

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a measurement (None: a dropout)."""
        self.estimator.update(z)

    @property
    def mean(self) -> np.ndarray:
        """The estimated pose [x, y, theta]."""
        return self.estimator.mean


def make_sensing(scenario: Scenario, built, seed: int) -> Sensing:
    """Camera and filter from the scenario's [camera] / [estimator] tables (none if absent)."""
    cam_cfg = getattr(scenario, "camera", None)
    est_cfg = getattr(scenario, "estimator", None)
    if cam_cfg is None or cam_cfg.kind == "none":
        return Sensing()
    from stickslip_mj.closed_loop.camera import make_camera
    from stickslip_mj.closed_loop.estimation import make_estimator

    camera = make_camera(dataclasses.replace(cam_cfg, seed=seed), built, scenario.world)
    estimator = None
    stop = getattr(getattr(scenario, "physics", None), "stop_distance", 0.0)
    if est_cfg is not None and est_cfg.kind != "none":
        estimator = make_estimator(est_cfg, camera, np.asarray(scenario.start, float))
        robot = built.preset.robot
        # Where the robot turns about is not known to the filter: any point under the platform.
        estimator.rotation_lever = robot.platform_radius
        estimator = FrictionLimitedPrediction(estimator, robot.friction * 9.81,
                                              robot.leg_radius)
        stop = est_cfg.stop_distance
    return Sensing(camera=camera, estimator=estimator, stop_distance=stop)


def run_physics(scenario: Scenario, kinds: Sequence[str] = CONTROLLERS, *,
                preset: str | None = None, t_end: float | None = None, seed: int = 0,
                obstacle_kind: str = "disc", nthread: int = 0,
                progress: Callable[[float], None] | None = None) -> list[LoopResult]:
    """Run the scenario on the physics model, one robot per controller kind, in one batch."""
    for k in kinds:
        if k not in CONTROLLERS:
            raise UserError(f"unknown controller {k!r}; accepted: {', '.join(CONTROLLERS)}")
    setup = setup_for(scenario, preset=preset, t_end=t_end)
    built = build_navigation_model(setup.preset, scenario.world, obstacle_kind=obstacle_kind)
    imap = InverseMap.for_model(build_model(setup.preset))
    try:
        ctrls = make_controllers(scenario, kinds, setup.u_max, setup.settings.control_period)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    sensing = [make_sensing(scenario, built, seed) for _ in kinds]
    results = run_closed_loop([built] * len(kinds), ctrls, [imap] * len(kinds),
                              world=scenario.world, start=scenario.start, goal=scenario.goal,
                              settings=setup.settings, labels=list(kinds), sensing=sensing,
                              nthread=nthread, progress=progress)
    world_meta = world_to_meta(scenario)
    out = []
    for r in results:
        tr = r.trajectory
        meta = dict(tr.meta, world=world_meta, goal=[float(v) for v in scenario.goal],
                    controller=r.label, scenario=scenario.name, u_max=setup.u_max.tolist(),
                    u_max_source=setup.u_max_source)
        out.append(dataclasses.replace(
            r, trajectory=dataclasses.replace(tr, meta=meta),
            extra=dict(u_max=setup.u_max.tolist(), u_max_source=setup.u_max_source,
                       preset=setup.preset, a=float(ctrls[0].a))))
    return out


def world_to_meta(scenario: Scenario) -> dict:
    """The world in the JSON form a trajectory's meta carries (read by the renderer)."""
    w = scenario.world
    return {"workspace": {"center": [float(v) for v in w.workspace.center],
                          "radius": float(w.workspace.radius)},
            "obstacles": [{"center": [float(v) for v in o.center], "radius": float(o.radius)}
                          for o in w.obstacles],
            "robot_radius": float(w.robot_radius)}


def save_result(result: LoopResult, folder: pathlib.Path, stem: str) -> tuple[pathlib.Path,
                                                                               pathlib.Path]:
    """Write the physics trajectory (renderable) and the control-rate log, atomically."""
    traj = result.trajectory.save(folder / f"{stem}.npz")
    log = atomic_savez(folder / f"{stem}_control.npz", dict(
        t=result.t, q=result.pose, used=result.used, measured=result.measured, u=result.u,
        direction=result.direction, distance=result.distance, clearance=result.clearance,
        goal=result.goal, summary=np.array(json.dumps(result.summary()))))
    return traj, log
