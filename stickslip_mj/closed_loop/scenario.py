"""The physics half of a scenario file: ``[physics]``, ``[camera]`` and ``[estimator]``.

``controllers`` reads the tables it knows (world, robot, navigation, controller, simulation,
error) and knows no MuJoCo; this module reads the tables of the MuJoCo closed loop, with their
ranges, and returns a :class:`PhysicsScenario`: the controllers' :class:`~controllers.Scenario`
plus these settings. Every ``stickslip`` command reads scenarios through :func:`load_scenario`,
which also takes the name of a shipped scenario (``paper_sim``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from controllers import Scenario, ScenarioError
from controllers import scenario_from_dict as controllers_scenario
from controllers.scenario import read_toml, settings, table
from stickslip_mj.viz.render import MAX_SIZE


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


TABLES = ("physics", "camera", "estimator")
"""The tables this module reads, beside the controllers' ones."""


@dataclass(frozen=True)
class PhysicsScenario(Scenario):
    """A validated scenario with the settings of the MuJoCo closed loop.

    Attributes:
        physics: MuJoCo closed-loop settings.
        camera: Camera settings.
        estimator: Estimator settings.
    """

    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    camera: CameraSettings = field(default_factory=CameraSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)


def scenario_from_dict(data: dict[str, Any], *, name: str = "scenario") -> PhysicsScenario:
    """Build and validate a :class:`PhysicsScenario` from parsed TOML.

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    base = controllers_scenario(data, name=name, extensions=TABLES)
    scen = PhysicsScenario(
        **{f.name: getattr(base, f.name) for f in fields(Scenario)},
        physics=settings(PhysicsSettings, table(data, "physics", False), "physics"),
        camera=settings(CameraSettings, table(data, "camera", False), "camera"),
        estimator=settings(EstimatorSettings, table(data, "estimator", False), "estimator"),
    )
    _check_ranges(scen)
    return scen


def _check_ranges(scen: PhysicsScenario) -> None:
    """Ranges of [physics], [camera] and [estimator] (types are checked by ``settings``)."""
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
        if val > MAX_SIZE:
            raise ScenarioError(f"{where} must be at most {MAX_SIZE} px, got {val}")
    if c.kind not in CAMERA_KINDS:
        raise ScenarioError(f"camera.kind must be one of {', '.join(CAMERA_KINDS)}, got {c.kind!r}")
    if e.kind not in ESTIMATOR_KINDS:
        raise ScenarioError(
            f"estimator.kind must be one of {', '.join(ESTIMATOR_KINDS)}, got {e.kind!r}"
        )


def load_scenario(path_or_name: str | Path) -> PhysicsScenario:
    """Read and validate a scenario file, or a shipped scenario by its name (``paper_sim``).

    Raises:
        ScenarioError: Missing or unreadable file, unknown name, bad TOML, or an invalid world
            or setting.
    """
    from stickslip_mj import resources

    path = Path(path_or_name)
    if not path.exists() and path.parent == Path("."):  # a bare name: a shipped scenario
        path = resources.scenario_path(path_or_name)
    return scenario_from_dict(read_toml(path), name=path.stem)
