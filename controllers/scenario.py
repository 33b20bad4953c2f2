"""Scenario files (TOML): the world, start and goal, and settings with defaults (see docs)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from controllers.laws import Argmax, FavouredController, Shaping, WholeSpaceController
from controllers.navigation import NavigationFunction
from controllers.velocity_error import PaperError, Spread
from controllers.world import Disc, ScenarioError, SphereWorld


@dataclass(frozen=True)
class NavigationSettings:
    """``[navigation]``: exponent k (>= 1) and heading length L_theta (m, None: robot radius)."""

    k: float = 4.0
    heading_length: float | None = None


@dataclass(frozen=True)
class ControllerSettings:
    """``[controller]``: limits (m/s, m/s, rad/s), a (1/m), argmax, shaping, control period (s)."""

    u_max: tuple[float, float, float] = (1e-2, 1e-2, 0.5)
    a: float = 1.0
    argmax: str = "rate"
    shaping: str = "none"
    dt: float = 0.01


@dataclass(frozen=True)
class SimulationSettings:
    """``[simulation]``: duration (s) and seed of the error draws."""

    t_end: float = 30.0
    seed: int = 0


@dataclass(frozen=True)
class ErrorSettings:
    """``[error]``: the Section IV error model (see :class:`~controllers.PaperError`)."""

    c_fav: float = 0.1
    c_mix: float = 0.6
    floor: float = 0.0
    spread: str = "std"


@dataclass(frozen=True)
class PhysicsSettings:
    """``[physics]``: the MuJoCo closed loop.

    Attributes:
        control_period: s, the law is evaluated and held this long.
        t_end: s, duration.
        preset: robot preset ("nominal" or "as-built"; checked when the model is built).
        record_every: timesteps between recorded samples (>= 1).
        stop_distance: m, stop when the true distance to the goal is under it (0: never).
        u_max_cap: m/s, m/s, rad/s; the favoured law's u_max is the calibration's (constraint
            (3)-(4)) capped by these, for the "other constraints" of the paper's Section II-B
            (sensing rate, power). Default: no cap.
    """

    control_period: float = 0.01
    t_end: float = 20.0
    preset: str = "as-built"
    record_every: int = 50
    stop_distance: float = 0.0
    u_max_cap: tuple[float, float, float] = (math.inf, math.inf, math.inf)


CAMERA_KINDS = ("none", "analytic", "rendered")
ESTIMATOR_KINDS = ("none", "kalman")


@dataclass(frozen=True)
class CameraSettings:
    """``[camera]``: the CCD camera of Section V (see docs/experiment.md).

    Attributes:
        kind: "none", "analytic" (true pose + Gaussian noise) or "rendered" (EGL image, LEDs).
        rate: frames per second, Hz.
        width, height: image size of the rendered camera, px.
        pixel_noise: std of the rendered camera's sensor noise per channel, grey levels (0-255).
        sigma_xy: std of the x and y measurement errors, m (the analytic camera's noise and the
            covariance an estimator assumes for either kind).
        sigma_theta: std of the heading measurement error, rad (likewise).
        seed: seed of the sensor noise.
    """

    kind: str = "none"
    rate: float = 25.0
    width: int = 640
    height: int = 480
    pixel_noise: float = 16.0
    sigma_xy: float = 2.5e-5
    sigma_theta: float = 4.0e-3
    seed: int = 0


@dataclass(frozen=True)
class EstimatorSettings:
    """``[estimator]``: the pose Kalman filter (see stickslip_mj/closed_loop/estimation.py).

    Attributes:
        kind: "none" (use the raw measurements) or "kalman".
        process_noise_xy: m/sqrt(s), random-walk density of x and y.
        process_noise_theta: rad/sqrt(s), random-walk density of theta.
        velocity_noise_ratio: std of the commanded-velocity error as a share of |u| per axis.
        stop_distance: m, the run stops when the estimated distance to the goal is under it.
    """

    kind: str = "none"
    process_noise_xy: float = 1.0e-4
    process_noise_theta: float = 1.0e-2
    velocity_noise_ratio: float = 0.3
    stop_distance: float = 1.0e-4


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        world: The sphere world.
        start: Start pose ``(3,)`` (m, m, rad).
        goal: Goal pose ``(3,)`` (m, m, rad).
        navigation: Navigation settings.
        controller: Controller settings.
        simulation: Simulation settings.
        error: Error-model settings.
        name: A label (the file stem).
        physics: MuJoCo closed-loop settings.
        camera: Camera settings.
        estimator: Estimator settings.
    """

    world: SphereWorld
    start: np.ndarray
    goal: np.ndarray
    navigation: NavigationSettings = field(default_factory=NavigationSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    error: ErrorSettings = field(default_factory=ErrorSettings)
    name: str = "scenario"
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    camera: CameraSettings = field(default_factory=CameraSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)

    def navigation_function(self) -> NavigationFunction:
        """The navigation function for this world and goal with the configured k."""
        return NavigationFunction(
            self.world, self.goal, self.navigation.k, self.navigation.heading_length
        )

    def make_controller(
        self, kind: str, nav: NavigationFunction | None = None
    ) -> FavouredController | WholeSpaceController:
        """The law ``"favoured"`` or ``"whole-space"`` with the configured limits."""
        nav = nav or self.navigation_function()
        c = self.controller
        if kind == "favoured":
            return FavouredController(
                nav, np.asarray(c.u_max), c.a, Argmax(c.argmax), Shaping(c.shaping)
            )
        if kind == "whole-space":
            return WholeSpaceController(nav, np.asarray(c.u_max), c.a, Shaping(c.shaping))
        raise ScenarioError(f"controller must be 'favoured' or 'whole-space', got {kind!r}")

    def error_model(self) -> PaperError:
        """The Section IV error model with the configured constants."""
        e = self.error
        return PaperError(
            np.asarray(self.controller.u_max), e.c_fav, e.c_mix, e.floor, Spread(e.spread)
        )


_TOP = {
    "workspace",
    "obstacles",
    "robot",
    "navigation",
    "controller",
    "simulation",
    "error",
    "physics",
    "camera",
    "estimator",
}
_MAX_IMAGE_PX = 4096  # the renderer's largest image side


def _table(data: dict[str, Any], key: str, required: bool) -> dict[str, Any]:
    val = data.get(key)
    if val is None:
        if required:
            raise ScenarioError(f"missing [{key}] table")
        return {}
    if not isinstance(val, dict):
        raise ScenarioError(f"[{key}] must be a table")
    return val


def _number(tab: dict[str, Any], key: str, where: str) -> float:
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise ScenarioError(f"{where}.{key} must be a finite number, got {val!r}")
    return float(val)


def _vector(tab: dict[str, Any], key: str, where: str, n: int) -> tuple[float, ...]:
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if (
        not isinstance(val, list)
        or len(val) != n
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in val)
        or not all(math.isfinite(v) for v in val)
    ):
        raise ScenarioError(f"{where}.{key} must be {n} finite numbers, got {val!r}")
    return tuple(float(v) for v in val)


def _settings(cls: type, tab: dict[str, Any], where: str) -> Any:
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(tab) - set(names))
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]} (known: {', '.join(names)})")
    kwargs: dict[str, Any] = {}
    for key, val in tab.items():
        default = names[key].default
        if isinstance(default, tuple):
            kwargs[key] = _vector(tab, key, where, len(default))
        elif isinstance(default, str):
            if not isinstance(val, str):
                raise ScenarioError(f"{where}.{key} must be a string, got {val!r}")
            kwargs[key] = val
        elif isinstance(default, int) and not isinstance(default, bool):
            low = 0 if key == "seed" else 1
            if isinstance(val, bool) or not isinstance(val, int) or val < low:
                raise ScenarioError(f"{where}.{key} must be an integer >= {low}, got {val!r}")
            kwargs[key] = val
        else:
            kwargs[key] = _number(tab, key, where)
    return cls(**kwargs)


def scenario_from_dict(data: dict[str, Any], *, name: str = "scenario") -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML.

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise ScenarioError(f"unknown table [{unknown[0]}] (known: {', '.join(sorted(_TOP))})")
    ws = _table(data, "workspace", True)
    robot = _table(data, "robot", True)
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list) or not all(isinstance(o, dict) for o in obstacles):
        raise ScenarioError("obstacles must be an array of tables [[obstacles]]")
    discs = tuple(
        Disc(_vector(o, "center", f"obstacles[{i}]", 2), _number(o, "radius", f"obstacles[{i}]"))
        for i, o in enumerate(obstacles)
    )
    world = SphereWorld(
        Disc(_vector(ws, "center", "workspace", 2), _number(ws, "radius", "workspace")),
        discs,
        _number(robot, "radius", "robot"),
    )
    start = world.check_pose(_vector(robot, "start", "robot", 3), "robot.start")
    goal = world.check_pose(_vector(robot, "goal", "robot", 3), "robot.goal")
    scen = Scenario(
        world=world,
        start=start,
        goal=goal,
        navigation=_settings(NavigationSettings, _table(data, "navigation", False), "navigation"),
        controller=_settings(ControllerSettings, _table(data, "controller", False), "controller"),
        simulation=_settings(SimulationSettings, _table(data, "simulation", False), "simulation"),
        error=_settings(ErrorSettings, _table(data, "error", False), "error"),
        name=name,
        physics=_settings(PhysicsSettings, _table(data, "physics", False), "physics"),
        camera=_settings(CameraSettings, _table(data, "camera", False), "camera"),
        estimator=_settings(EstimatorSettings, _table(data, "estimator", False), "estimator"),
    )
    if scen.controller.argmax not in {m.value for m in Argmax}:
        raise ScenarioError(
            f"controller.argmax must be 'rate' or 'paper', got {scen.controller.argmax!r}"
        )
    if scen.controller.shaping not in {m.value for m in Shaping}:
        raise ScenarioError(
            f"controller.shaping must be 'none' or 'log', got {scen.controller.shaping!r}"
        )
    if scen.error.spread not in {m.value for m in Spread}:
        raise ScenarioError(f"error.spread must be 'std' or 'variance', got {scen.error.spread!r}")
    if not scen.controller.dt > 0:
        raise ScenarioError(f"controller.dt must be > 0 s, got {scen.controller.dt}")
    if not scen.simulation.t_end > 0:
        raise ScenarioError(f"simulation.t_end must be > 0 s, got {scen.simulation.t_end}")
    _check_section_v(scen)
    # Build the objects once so every setting is checked here, at the boundary.
    nav = scen.navigation_function()
    for kind in ("favoured", "whole-space"):
        scen.make_controller(kind, nav)
    scen.error_model()
    return scen


def _check_section_v(scen: Scenario) -> None:
    """Ranges of [physics], [camera] and [estimator] (types are checked by _settings)."""
    p, c, e = scen.physics, scen.camera, scen.estimator
    positive = [
        ("physics.control_period", p.control_period, "s"),
        ("physics.t_end", p.t_end, "s"),
        ("camera.rate", c.rate, "Hz"),
        ("camera.sigma_xy", c.sigma_xy, "m"),
        ("camera.sigma_theta", c.sigma_theta, "rad"),
    ]
    for where, val, unit in positive:
        if not val > 0:
            raise ScenarioError(f"{where} must be > 0 {unit}, got {val}")
    at_least_zero = [
        ("physics.stop_distance", p.stop_distance, "m"),
        ("camera.pixel_noise", c.pixel_noise, "grey levels"),
        ("estimator.process_noise_xy", e.process_noise_xy, "m/sqrt(s)"),
        ("estimator.process_noise_theta", e.process_noise_theta, "rad/sqrt(s)"),
        ("estimator.velocity_noise_ratio", e.velocity_noise_ratio, ""),
        ("estimator.stop_distance", e.stop_distance, "m"),
    ]
    for where, val, unit in at_least_zero:
        if not val >= 0:
            raise ScenarioError(f"{where} must be >= 0 {unit}".rstrip() + f", got {val}")
    if not p.preset:
        raise ScenarioError("physics.preset must name a preset, e.g. 'as-built' or 'nominal'")
    for where, val in (("camera.width", c.width), ("camera.height", c.height)):
        if val > _MAX_IMAGE_PX:
            raise ScenarioError(f"{where} must be at most {_MAX_IMAGE_PX} px, got {val}")
    if c.kind not in CAMERA_KINDS:
        raise ScenarioError(f"camera.kind must be one of {', '.join(CAMERA_KINDS)}, got {c.kind!r}")
    if e.kind not in ESTIMATOR_KINDS:
        raise ScenarioError(
            f"estimator.kind must be one of {', '.join(ESTIMATOR_KINDS)}, got {e.kind!r}"
        )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ScenarioError: Missing or unreadable file, bad TOML, or an invalid world or setting.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {str(p)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario {str(p)!r} is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {str(p)!r} is not valid TOML: {exc}") from None
    return scenario_from_dict(data, name=p.stem)
