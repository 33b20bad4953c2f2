"""Finite sets of favoured half-directions and their positive spanning constant kappa."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from controllers.errors import ScenarioError

KAPPA_MIN = 1e-9
"""A set whose spanning constant kappa is at most this is refused as not positively spanning.

kappa is the distance from the origin to the nearest facet of the hull of the unit vectors; the
hull's facet offsets carry ~1e-16 rounding, so a set with the origin on a facet (exactly not
spanning) reads |kappa| ~ 1e-16, far below this, and any usable set has kappa far above it
(the condition on the error, c_k < kappa w_min / (h w_k), needs kappa > 0 with room to spare).
"""

_AXES = np.repeat(np.eye(3), 2, axis=0) * np.tile([1.0, -1.0], 3)[:, None] + 0.0
"""+x, -x, +y, -y, +theta, -theta."""

PHYSICS = "physics"
"""``[controller] directions`` keyword for the favoured set shipped with the physics error map."""


def spanning_constant(vectors: np.ndarray) -> float:
    """The positive spanning constant kappa = min over unit w of max_k w.d_k, d_k ``(K, 3)``.

    This is the support function of the hull P = conv{d_k} minimised over the sphere, i.e. the
    signed distance from the origin to the nearest facet of P: > 0 exactly when the origin is
    interior to P, which is when the d_k positively span R^3 (no closed half-space holds them
    all). Equivalently kappa = min over unit g of max_k (-g.d_k), the guaranteed descent rate.

    Args:
        vectors: Unit vectors ``(K, 3)``.

    Returns:
        kappa in (0, 1] for a positively spanning set. For any other set a number <= 0 (0 when
        flat or with fewer than 4 vectors; the nearest facet's signed offset, not the minimum,
        when the origin is outside the hull): only its sign is meaningful there.
    """
    d = np.asarray(vectors, dtype=float)
    if len(d) < 4:
        return 0.0
    try:
        hull = ConvexHull(d)
    except QhullError:  # all in one plane: no 3-D hull, and not spanning
        return 0.0
    # equations: unit outward normal nu and offset b with nu.x + b <= 0 inside; distance = -b.
    return float(np.min(-hull.equations[:, 3]))


@dataclass(frozen=True)
class HalfDirections:
    """Favoured half-directions d_k of the scaled body velocity space, and optional speeds.

    The space is the law's: ``v = (u_x, u_y, L_theta u_theta)`` in m/s with ``argmax="rate"``
    (the rotation measured as the arc at the heading length, as :class:`~controllers.Argmax`
    scales it) and ``v = u`` with ``argmax="paper"``.

    Attributes:
        vectors: The half-directions ``(K, 3)``; normalised to unit length here.
        speeds: Speed limit along each ``(K,)`` in the scaled space (m/s), or None: the largest
            speed along d_k inside the per-axis box ``|u_i| <= u_i^max`` (the "box rule").
        name: ``"axes"`` for the six signed axes (direction codes 0, 1, 2 as eq. (5)), else a
            label; any other set reports the index k into it.
        kappa: The positive spanning constant (:func:`spanning_constant`), computed here.
        lines: ``(K,)`` line of each direction: d_k and -d_k (if both are in the set) share
            one; the hysteresis favours the previous direction's whole line, as eq. (5)'s
            hysteresis favours a whole axis.
    """

    vectors: np.ndarray
    speeds: np.ndarray | None = None
    name: str = "custom"
    kappa: float = field(init=False, compare=False)
    lines: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        where = "controller.directions"
        d = np.asarray(self.vectors, dtype=float)
        if d.ndim != 2 or d.shape[1] != 3 or len(d) == 0:
            raise ScenarioError(f"{where} must be a list of 3-vectors, got shape {d.shape}")
        if not np.all(np.isfinite(d)):
            raise ScenarioError(f"{where} must be finite, got {d.tolist()}")
        norm = np.linalg.norm(d, axis=1)
        if np.any(norm == 0):
            k = int(np.flatnonzero(norm == 0)[0])
            raise ScenarioError(f"{where}[{k}] is the zero vector; each half-direction must be "
                                f"non-zero")
        d = d / norm[:, None]
        if self.name == "axes" and not np.array_equal(d, _AXES):
            raise ScenarioError(f"{where}: the name 'axes' is for the six signed axes only")
        kappa = spanning_constant(d)
        if not kappa > KAPPA_MIN:
            raise ScenarioError(
                f"{where}: the {len(d)} half-directions do not positively span R^3 (kappa = "
                f"{kappa:.3g}: some g has no descent direction); need >= 4 not all in one "
                f"closed half-space, e.g. 'axes'")
        if self.speeds is not None:
            s = np.asarray(self.speeds, dtype=float).reshape(-1)
            if s.shape != (len(d),) or not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise ScenarioError(f"{where}: speeds must be {len(d)} positive numbers (m/s), "
                                    f"got {s.tolist()}")
            object.__setattr__(self, "speeds", s)
        object.__setattr__(self, "vectors", d)
        object.__setattr__(self, "kappa", kappa)
        object.__setattr__(self, "lines", _lines(d, self.name))

    def __len__(self) -> int:
        """Number of half-directions K."""
        return len(self.vectors)

    @property
    def is_axes(self) -> bool:
        """Whether this is the six-axis set of eq. (5) (direction codes 0 x, 1 y, 2 theta)."""
        return self.name == "axes"

    def codes(self, k: np.ndarray) -> np.ndarray:
        """Direction codes reported for indices ``k`` into the set: the axis for "axes", else k."""
        return self.lines[k] if self.is_axes else np.asarray(k)

    def indices(self, codes: np.ndarray) -> np.ndarray:
        """An index into the set on the line of each code (-1 stays -1): :meth:`codes` undone."""
        c = np.asarray(codes, dtype=int)
        return np.where(c >= 0, 2 * c, -1) if self.is_axes else c


def _lines(d: np.ndarray, name: str) -> np.ndarray:
    """Line index of each unit vector: antiparallel pairs share one (numbered by first use)."""
    if name == "axes":
        return np.array([0, 0, 1, 1, 2, 2])
    lines = np.arange(len(d))
    for i, j in itertools.combinations(range(len(d)), 2):
        if lines[j] == j and np.dot(d[i], d[j]) < -1 + 1e-12:
            lines[j] = lines[i]
    return lines


def _is_finite(x: object) -> bool:
    """A finite int or float (not a bool); an int too large for a float is not."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    try:
        return bool(np.isfinite(float(x)))
    except OverflowError:
        return False


def axes() -> HalfDirections:
    """The six signed axes of eq. (5): +x, -x, +y, -y, +theta, -theta (kappa = 1/sqrt 3)."""
    return HalfDirections(_AXES, name="axes")


def cube_directions(speeds: np.ndarray | None = None) -> HalfDirections:
    """The 26 directions of the cube: 6 axes, 12 face diagonals, 8 corner diagonals.

    The first six are :func:`axes` in its order (reported as indices 0..5, not axis codes).

    Args:
        speeds: Speed limits ``(26,)`` in the scaled space (m/s), or None for the box rule.
    """
    ax = axes().vectors
    rest = [v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3)
            if np.count_nonzero(v) >= 2]
    rest.sort(key=lambda v: np.count_nonzero(v))
    return HalfDirections(np.vstack([ax, np.array(rest)]), speeds, name="cube26")


def half_directions(value: object, where: str = "controller.directions") -> HalfDirections:
    """The set a ``[controller] directions`` value names: ``"axes"`` or a list of 3-vectors.

    ``"physics"`` (the favoured set shipped with ``stickslip_mj``'s error map) is resolved by
    the caller (:meth:`~controllers.Scenario.make_controller`); here it is refused.

    Raises:
        ScenarioError: One line naming ``where``: an unknown word, a malformed list, a zero or
            non-finite vector, or a set that does not positively span R^3.
    """
    if isinstance(value, HalfDirections):
        return value
    if value == "axes":
        return axes()
    if value == PHYSICS:
        raise ScenarioError(
            f"{where} = 'physics' needs the favoured set shipped with stickslip_mj's "
            f"whole-space map, which only stickslip_mj reads; use 'axes' or a list of 3-vectors "
            f"here")
    if isinstance(value, str) or not isinstance(value, list | tuple):
        raise ScenarioError(f"{where} must be 'axes', 'physics' or a list of 3-vectors, got "
                            f"{value!r:.80}")
    for i, v in enumerate(value):
        if not (isinstance(v, list | tuple) and len(v) == 3 and all(map(_is_finite, v))):
            raise ScenarioError(f"{where}[{i}] must be 3 finite numbers, got {v!r:.80}")
    return HalfDirections(np.array(value, dtype=float).reshape(-1, 3))
