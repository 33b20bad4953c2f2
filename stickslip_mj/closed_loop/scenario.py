"""The physics half of a scenario file: ``[physics]``, ``[camera]`` and ``[estimator]``.

``controllers`` reads the tables it knows (world, robot, navigation, controller, simulation,
error) and knows no MuJoCo; this module reads the tables of the MuJoCo closed loop, with their
ranges, and returns a :class:`PhysicsScenario`: the controllers' :class:`~controllers.Scenario`
plus these settings. Every ``stickslip`` command reads scenarios through :func:`load_scenario`,
which also takes the name of a shipped scenario (``paper_sim``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from controllers import Scenario, ScenarioError
from controllers import scenario_from_dict as controllers_scenario
from controllers.toml_tables import read_toml, settings, table
from stickslip_mj.maps.strategies import DRIVES
from stickslip_mj.physics.params import PRESET_NAMES, get_preset
from stickslip_mj.render.renderer import MAX_SIZE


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
        drive: how requests become axis commands (closed_loop.episodes.drive_map): a drive
            strategy of maps.strategies ("superpose", "budget", "vector") through the per-axis
            inverse map, or "learned", the whole-space map (maps.whole_space).
    """

    control_period: float = 0.01
    t_end: float = 20.0
    preset: str = "as-built"
    record_every: int = 50
    stop_distance: float = 0.0
    u_max_cap: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    drive: str = "superpose"


LEARNED = "learned"
"""``[physics] drive`` of the learned whole-space map."""
PHYSICS_DRIVES = (*DRIVES, LEARNED)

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
        blur: std of the rendered camera's optical blur (Gaussian point spread function), px
            (0: none). With the fixed framing the pixel size at the plate is the workspace
            diameter x 1.02 / height (0.32 mm at 480 px for a 75 mm workspace).
        sigma_xy: std of the x and y measurement errors, m (the analytic camera's noise and the
            covariance an estimator assumes for either kind; the default is the rendered
            camera's at the default 640 x 480, 16 grey levels, no blur).
        sigma_theta: std of the heading measurement error, rad (likewise).
        seed: seed of the sensor noise.
    """

    kind: str = "none"
    rate: float = 25.0
    width: int = 640
    height: int = 480
    pixel_noise: float = 16.0
    blur: float = 0.0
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
class RobotPhysics:
    """A robot's own MuJoCo model: its preset and build seed.

    Attributes:
        preset: The robot's preset (one of ``PRESET_NAMES``); the scenario's
            ``physics.preset`` when its ``[[robots]]`` table gives none (and for ``[robot]``).
        seed: The robot's build seed (an integer >= 0; the as-built robot with its
            imperfections drawn from it, physics.params.robot_preset), or None when the table
            gives none.
    """

    preset: str
    seed: int | None = None


ROBOT_KEYS = ("preset", "seed")
"""The keys of each ``[[robots]]`` table this module reads, beside the controllers' ones."""


@dataclass(frozen=True)
class PhysicsScenario(Scenario):
    """A validated scenario of N >= 1 robots with the settings of the MuJoCo closed loop.

    ``[physics]``, ``[camera]`` and ``[estimator]`` apply to every robot; each robot's own
    preset and build seed are in :attr:`robot_physics`. Both models run it; the physics puts a
    team's robots in one MuJoCo scene (stickslip_mj.closed_loop.team), one robot in its own
    model (stickslip_mj.closed_loop.episodes).

    Attributes:
        physics: MuJoCo closed-loop settings (shared).
        camera: Camera settings (shared).
        estimator: Estimator settings (shared).
        robot_physics: Each robot's preset and build seed, in table order.
    """

    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    camera: CameraSettings = field(default_factory=CameraSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    robot_physics: tuple[RobotPhysics, ...] = ()


def scenario_from_dict(data: dict[str, Any], *, name: str = "scenario",
                       teams: bool = False) -> PhysicsScenario:
    """Build and validate a :class:`PhysicsScenario` from parsed TOML.

    Args:
        data: The parsed TOML.
        name: A label.
        teams: Whether the caller runs teams (``stickslip navigate``); otherwise a scenario of
            several robots is refused, one line.

    Raises:
        ScenarioError: One line naming the first missing, unknown or invalid element.
    """
    base = controllers_scenario(data, name=name, extensions=TABLES, robot_keys=ROBOT_KEYS)
    if base.is_team and not teams:
        raise ScenarioError(f"this scenario has several robots ({base.n_robots}, [[robots]]); "
                            f"here give one [robot] (stickslip navigate runs several)")
    phys = _physics_settings(table(data, "physics", False))
    scen = PhysicsScenario(
        **{f.name: getattr(base, f.name) for f in fields(Scenario)},
        physics=phys,
        camera=settings(CameraSettings, table(data, "camera", False), "camera"),
        estimator=settings(EstimatorSettings, table(data, "estimator", False), "estimator"),
        robot_physics=_robot_physics(data.get("robots"), phys),
    )
    _check_ranges(scen)
    for r in scen.robot_physics:  # each robot's timestep must divide the shared control period
        _check_timing(dataclasses.replace(scen.physics, preset=r.preset))
    return scen


def _robot_physics(tables: list[dict[str, Any]] | None, phys: PhysicsSettings
                   ) -> tuple[RobotPhysics, ...]:
    """Each robot's preset and seed (``[robot]``, no tables: the ``[physics]`` preset)."""
    if tables is None:  # physics.preset is checked with the other ranges
        return (RobotPhysics(phys.preset),)
    robots = []
    for i, tab in enumerate(tables):
        preset = tab.get("preset", phys.preset)
        if not isinstance(preset, str) or preset not in PRESET_NAMES:
            raise ScenarioError(f"robots[{i}].preset must be one of {', '.join(PRESET_NAMES)}, "
                                f"got {preset!r}")
        seed = tab.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                                 or not 0 <= seed < 2**63):
            raise ScenarioError(f"robots[{i}].seed must be an integer >= 0, got {seed!r}")
        if seed is not None and preset != "as-built":
            raise ScenarioError(f"robots[{i}].seed draws an as-built robot's imperfections, but "
                                f"robots[{i}].preset is {preset!r}; give preset = \"as-built\" "
                                f"or no seed")
        robots.append(RobotPhysics(preset, seed))
    return tuple(robots)


def _physics_settings(tab: dict[str, Any]) -> PhysicsSettings:
    """``[physics]``; ``u_max_cap`` takes ``inf`` (no cap on that axis), so it is read here."""
    tab = dict(tab)
    cap = tab.pop("u_max_cap", None)
    phys = settings(PhysicsSettings, tab, "physics")
    if cap is None:
        return phys
    ok = isinstance(cap, list) and len(cap) == 3 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in cap)
    if ok:
        try:
            values = tuple(float(v) for v in cap)
        except OverflowError:  # an integer beyond any float
            ok = False
    if not ok or not all(v > 0 for v in values):  # NaN fails too
        shown = repr(cap) if len(repr(cap)) <= 80 else repr(cap)[:77] + "..."
        raise ScenarioError(f"physics.u_max_cap must be 3 numbers > 0 (m/s, m/s, rad/s; inf: no "
                            f"cap on that axis), got {shown}")
    return dataclasses.replace(phys, u_max_cap=values)


def _check_timing(p: PhysicsSettings) -> None:
    """The control period in whole records of the preset's timestep; at least one period."""
    if p.preset not in PRESET_NAMES:
        raise ScenarioError(f"physics.preset must be one of {', '.join(PRESET_NAMES)}, got "
                            f"{p.preset!r}")
    dt = get_preset(p.preset).numerics.timestep
    steps = round(p.control_period / dt) if p.control_period / dt < 2**62 else 0
    if steps < p.record_every or steps % p.record_every or \
            abs(steps * dt - p.control_period) > 1e-12:
        raise ScenarioError(
            f"physics.control_period = {p.control_period:g} s must be a whole multiple of "
            f"physics.record_every = {p.record_every} timesteps of {dt:g} s "
            f"(e.g. {p.record_every * dt * max(1, round(0.01 / (p.record_every * dt))):g} s)")
    if p.t_end < p.control_period:
        raise ScenarioError(f"physics.t_end = {p.t_end:g} s is shorter than one control period, "
                            f"physics.control_period = {p.control_period:g} s")


def _check_ranges(scen: PhysicsScenario) -> None:
    """Ranges of [physics], [camera] and [estimator] (types are checked by ``settings``)."""
    p, c, e = scen.physics, scen.camera, scen.estimator
    # Noise beyond the upper bounds is no sensor and no model: a position error wider than the
    # workspace, a heading error beyond half a turn, a velocity error ten times the velocity.
    ws = scen.world.workspace.radius
    # (name, value, unit, zero accepted, (upper bound, its unit) or None)
    ranges = [
        ("physics.control_period", p.control_period, "s", False, None),
        ("physics.t_end", p.t_end, "s", False, None),
        ("camera.rate", c.rate, "Hz", False, None),
        ("camera.sigma_xy", c.sigma_xy, "m", False, (ws, "m, the workspace radius")),
        ("camera.sigma_theta", c.sigma_theta, "rad", False, (math.pi, "rad")),
        ("physics.stop_distance", p.stop_distance, "m", True, None),
        ("camera.pixel_noise", c.pixel_noise, "grey levels", True, None),
        ("camera.blur", c.blur, "px", True, None),
        ("estimator.process_noise_xy", e.process_noise_xy, "m/sqrt(s)", True,
         (ws, "m/sqrt(s), the workspace radius")),
        ("estimator.process_noise_theta", e.process_noise_theta, "rad/sqrt(s)", True,
         (math.pi, "rad/sqrt(s)")),
        ("estimator.velocity_noise_ratio", e.velocity_noise_ratio, "", True, (10.0, "")),
        ("estimator.stop_distance", e.stop_distance, "m", True, None),
    ]
    for where, val, unit, zero, _ in ranges:  # every lower bound first, then the upper ones
        if not (val >= 0 if zero else val > 0):
            raise ScenarioError(f"{where} must be {'>=' if zero else '>'} 0 {unit}".rstrip()
                                + f", got {val}")
    for where, val, _, _, (high, unit) in (r for r in ranges if r[4] is not None):
        if not val <= high:
            raise ScenarioError(f"{where} must be at most {high:g}"
                                + (f" ({unit})" if unit else "") + f", got {val}")
    _check_timing(p)
    for where, val in (("camera.width", c.width), ("camera.height", c.height)):
        if val > MAX_SIZE:
            raise ScenarioError(f"{where} must be at most {MAX_SIZE} px, got {val}")
    if p.drive not in PHYSICS_DRIVES:
        raise ScenarioError(f"physics.drive must be one of {', '.join(PHYSICS_DRIVES)}, got "
                            f"{p.drive!r}")
    if c.kind not in CAMERA_KINDS:
        raise ScenarioError(f"camera.kind must be one of {', '.join(CAMERA_KINDS)}, got {c.kind!r}")
    if e.kind not in ESTIMATOR_KINDS:
        raise ScenarioError(
            f"estimator.kind must be one of {', '.join(ESTIMATOR_KINDS)}, got {e.kind!r}"
        )


def load_scenario(path_or_name: str | Path, *, teams: bool = False) -> PhysicsScenario:
    """Read and validate a scenario file, or a shipped scenario by its name (``paper_sim``).

    ``teams`` as in :func:`scenario_from_dict` (``[robot]`` or ``[[robots]]``).

    Raises:
        ScenarioError: Missing or unreadable file, unknown name, bad TOML, or an invalid world
            or setting.
    """
    path = scenario_file(path_or_name)
    return scenario_from_dict(read_toml(path), name=path.stem, teams=teams)


def scenario_file(path_or_name: str | Path) -> Path:
    """The file a path names, or the shipped scenario a bare name (``paper_sim``) names."""
    from stickslip_mj.core import resources

    path = Path(path_or_name)
    if not path.exists() and path.parent == Path("."):  # a bare name: a shipped scenario
        path = resources.scenario_path(path_or_name)
    return path
