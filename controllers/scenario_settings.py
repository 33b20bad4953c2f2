"""A scenario's settings tables: ``[navigation]``, ``[controller]``, ``[simulation]``, ``[error]``.

The frozen dataclasses with their defaults (this tool's, or the paper's by name), the values a
key may take, and the parsers of the two keys that are not plain numbers or strings (``k`` and
``directions``). ``controllers.scenario`` reads them from a file and checks their ranges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controllers.directions import PHYSICS, half_directions
from controllers.errors import ScenarioError
from controllers.navcheck import AUTO
from controllers.toml_tables import is_finite_number, short_repr

CONTROLLERS = ("favoured", "whole-space")
"""The laws a scenario can make (:meth:`Scenario.make_controller`)."""

MAX_HEADING_LENGTH = 10.0
"""``navigation.heading_length`` at most this many free workspace radii.

L_theta turns a heading error into a length (by default the robot's radius, the arc its rim
sweeps); at 10 radii a tenth of a radian of heading already weighs as much as the whole
workspace, and a far longer one overflows the navigation function's heading term.
"""


def k_setting(val: object, where: str) -> float | str:
    """``[navigation] k``: ``"auto"`` or a finite number >= 1.

    Its upper bound depends on the world and the law's step, so it is checked with the other
    settings (:func:`k_bound`, :func:`controllers.navcheck.check_k_bound`).
    """
    if val == AUTO:
        return AUTO
    if not is_finite_number(val) or float(val) < 1:  # type: ignore[arg-type]
        raise ScenarioError(f"{where} must be \"auto\" or a finite number >= 1, got "
                            f"{short_repr(val)}")
    return float(val)  # type: ignore[arg-type]


TRANSFORMATION = "transformation"
NAVIGATION_KINDS = ("rimon-koditschek", TRANSFORMATION)
"""``[navigation] kind``: the paper's function (k checked or picked) or the navigation
transformation to a point world (:class:`~controllers.TransformationNavigation`, no k)."""
DEFAULTS = ("tool", "paper")
"""``[navigation] defaults``: this tool's (k = "auto", shaping "log") or the paper's (k = 4,
shaping "none"); keys given in the file override either."""
PAPER_DEFAULTS = {"navigation": {"k": 4.0},
                  "controller": {"shaping": "none", "line_search": False}}
"""What ``defaults = "paper"`` sets where the file does not: the paper's k and its law on phi,
sampled as written (no line search)."""


@dataclass(frozen=True)
class NavigationSettings:
    """``[navigation]``: the function, its exponent and heading length, and the defaults.

    Attributes:
        kind: One of :data:`NAVIGATION_KINDS`.
        k: Exponent >= 1, or ``"auto"``: the smallest k that passes the check
            (:mod:`controllers.navcheck`); a given k that fails is refused before the run.
        heading_length: L_theta (m); None: the robot radius.
        defaults: One of :data:`DEFAULTS`.
    """

    k: float | str = field(default=AUTO, metadata={"parse": k_setting})
    heading_length: float | None = None
    kind: str = "rimon-koditschek"
    defaults: str = "tool"


@dataclass(frozen=True)
class ControllerSettings:
    """``[controller]``: limits (m/s, m/s, rad/s), a (1/m), argmax, shaping, control period (s).

    ``directions``: the favoured law's half-directions, ``"axes"`` (eq. (5)), ``"physics"``
    (the set shipped with the physics map, given by the caller) or a tuple of 3-vectors of the
    scaled body velocity space (:class:`~controllers.HalfDirections`). ``saturation``: how both
    laws saturate, ``"own"`` (each its own, the paper's), ``"rational"`` or ``"clip"``
    (:class:`~controllers.Saturation`). ``line_search``: shorten a held command whose step
    would not lower V (:mod:`controllers.line_search`; the paper's defaults turn it off).
    """

    u_max: tuple[float, float, float] = (1e-2, 1e-2, 0.5)
    a: float = 1.0
    argmax: str = "rate"
    shaping: str = "log"
    dt: float = 0.01
    directions: str | tuple[tuple[float, float, float], ...] = field(
        default="axes", metadata={"parse": lambda val, where: directions_setting(val, where)})
    saturation: str = "own"
    line_search: bool = True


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


def directions_setting(val: object, where: str) -> str | tuple[tuple[float, ...], ...]:
    """``[controller] directions``: "axes", "physics", or a positively spanning list of 3-vectors.

    Returns the word, or the unit vectors as a tuple of 3-tuples.

    Raises:
        ScenarioError: One line naming ``where`` (see :func:`~controllers.half_directions`).
    """
    if val == PHYSICS:
        return PHYSICS  # resolved, or refused, by Scenario.make_controller
    dirs = half_directions(val, where)
    return "axes" if dirs.is_axes else tuple(tuple(v) for v in dirs.vectors.tolist())
