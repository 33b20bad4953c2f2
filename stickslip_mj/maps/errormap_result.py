"""A measured velocity-error map: its result type, its file (``SCHEMA``) and the shipped maps.

:func:`stickslip_mj.maps.errormap.measure_errormap` measures one; :class:`ErrorMapResult` holds
the plane grid, the favoured-direction sweep and its constraint (3)-(4), and writes and reads
``errormap.npz`` checked field by field against :data:`SCHEMA`.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from stickslip_mj.core.files import remake, shipped
from stickslip_mj.core.schema import (
    ISO_DATE,
    SPIN_MAX,
    VELOCITY_MAX,
    VELOCITY_UNITS,
    Array,
    Exact,
    Num,
    Numbers,
    Schema,
    Section,
    Text,
    velocities,
)
from stickslip_mj.maps.calibration import TIMING
from stickslip_mj.maps.constraint import Constraint, scale_vector
from stickslip_mj.maps.provenance import check_provenance, made_on_section
from stickslip_mj.maps.strategies import DEFAULT_DRIVE, DRIVES
from stickslip_mj.physics.drive import AXIS_ORDER, Axis
from stickslip_mj.physics.model import BuiltModel, build_model

FORMAT = "stickslip_mj.errormap"
VERSION = 1
PLANES: dict[str, tuple[Axis, Axis]] = {"xy": (Axis.X, Axis.Y), "x-theta": (Axis.X, Axis.THETA),
                                        "y-theta": (Axis.Y, Axis.THETA)}


@dataclass(frozen=True)
class ErrorMapResult:
    """A measured error map over one plane of requests, with the favoured-direction sweep.

    Attributes:
        plane: 'xy', 'x-theta' or 'y-theta'.
        grid_a: requested values of the plane's first axis, (N,).
        grid_b: requested values of the second axis, (N,).
        requested: requested body velocity, (N, N, 3), [i, k] = (grid_a[i], grid_b[k]).
        performed: performed body velocity, (N, N, 3), m/s, m/s, rad/s.
        axis_requested: sweep along the favoured directions, (M, 3).
        axis_performed: its performed velocities, (M, 3).
        axis_spread: their half-window spread, (M, 3).
        constraint: (3)-(4) from the sweep.
        provenance: preset, seed, model hash, inverse-map date, timing, drive strategy.
    """

    plane: str
    grid_a: np.ndarray
    grid_b: np.ndarray
    requested: np.ndarray
    performed: np.ndarray
    axis_requested: np.ndarray
    axis_performed: np.ndarray
    axis_spread: np.ndarray
    constraint: Constraint
    provenance: dict

    @property
    def axes(self) -> tuple[Axis, Axis]:
        """The plane's two axes."""
        return PLANES[self.plane]

    @property
    def drive(self) -> str:
        """The drive strategy it was measured with (maps without the record: superpose)."""
        return str(self.provenance.get("drive", DEFAULT_DRIVE))

    @property
    def error(self) -> np.ndarray:
        """The error performed - requested, (N, N, 3)."""
        return self.performed - self.requested

    @property
    def axis_error(self) -> np.ndarray:
        """The error along the favoured-direction sweep, (M, 3)."""
        return self.axis_performed - self.axis_requested

    @property
    def u_max(self) -> np.ndarray:
        """u^max of (3), (3,), m/s, m/s, rad/s."""
        return self.constraint.u_max

    @property
    def c(self) -> np.ndarray:
        """c_ij of (3), (3, 3), SI."""
        return self.constraint.c

    @property
    def length_scale(self) -> float:
        """L, m: rotation is compared with translation as the foot speed L * omega."""
        return self.constraint.length_scale

    def error_norm(self, *, plane_only: bool = False) -> np.ndarray:
        """|e| with theta as the foot speed at L, (N, N), m/s.

        Args:
            plane_only: only the plane's two components (the error in the plane of the
                request, as in Fig. 2), not all three.
        """
        e = self.error * scale_vector(self.length_scale)
        if plane_only:
            e = e[..., [AXIS_ORDER.index(a) for a in self.axes]]
        return np.linalg.norm(e, axis=-1)

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write errormap.npz atomically (arrays plus a JSON header)."""
        head = dict(plane=self.plane, constraint=self.constraint.as_dict(),
                    provenance=self.provenance)
        arrays = dict(grid_a=self.grid_a, grid_b=self.grid_b, requested=self.requested,
                      performed=self.performed, axis_requested=self.axis_requested,
                      axis_performed=self.axis_performed, axis_spread=self.axis_spread,
                      u_max=self.u_max, c=self.c, c_scaled=self.constraint.c_scaled)
        return SCHEMA.write(path, head, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, *, built: BuiltModel | None = None
             ) -> ErrorMapResult:
        """Read an errormap.npz, checking every field (``SCHEMA``).

        Args:
            path: the file.
            built: if given, the map must have been measured on this model (preset, seed,
                model files, numerical settings where recorded).

        Raises:
            UserError: missing, corrupt or foreign file, a field of the wrong type, shape or
                range or inconsistent with the others (the message names it), or a map measured
                on another model than ``built``.
        """
        path = pathlib.Path(path)
        data = SCHEMA.read(path, hint="make it with `stickslip errormap`")
        h, d = data.header, data.arrays
        if built is not None:
            check_provenance(h["provenance"], built, what="error map", path=path,
                             made="measured",
                             fix=remake(path, f"stickslip errormap --preset "
                                              f"{built.preset.name} --plane {h['plane']} "
                                              f"--grid {len(d['grid_a'])}", folder=True))
        con = h["constraint"]
        constraint = Constraint(d["u_max"], d["c"], d["c_scaled"], np.array(con["exists"], bool),
                                float(con["margin"]), float(con["length_scale"]))
        return cls(h["plane"], d["grid_a"], d["grid_b"], d["requested"], d["performed"],
                   d["axis_requested"], d["axis_performed"], d["axis_spread"], constraint,
                   h["provenance"])


# (4) holds where sum_i c~_ij < 1; the sum is recomputed here in another order, so it may differ
# from the one favoured_constraint compared with 1 by a few ulp.
_SUM_SLACK = 1e-12


def _check_grids(h: dict, a: dict) -> str | None:
    """The grids within their axes' bounds, ``requested`` the plane grid, the sweep one-axis."""
    ia, ib = (AXIS_ORDER.index(x) for x in PLANES[h["plane"]])
    for name, j in (("grid_a", ia), ("grid_b", ib)):
        top = float(np.max(np.abs(a[name])))
        if top > VELOCITY_MAX[j]:
            unit = VELOCITY_UNITS[j]
            return (f"array {name!r} reaches |u_{AXIS_ORDER[j].value}| = {top:.6g} {unit}; at "
                    f"most {VELOCITY_MAX[j]:g} {unit} is physical")
    want = np.zeros_like(a["requested"])
    want[:, :, ia], want[:, :, ib] = a["grid_a"][:, None], a["grid_b"][None, :]
    if not np.array_equal(a["requested"], want):
        i, k, _ = (int(v) for v in np.argwhere(a["requested"] != want)[0])
        return (f"array 'requested' at [{i}, {k}] is {a['requested'][i, k].tolist()}; the "
                f"{h['plane']} grid (grid_a[{i}], grid_b[{k}]) gives {want[i, k].tolist()}")
    ones = np.count_nonzero(a["axis_requested"], axis=1)
    if np.any(ones != 1):
        i = int(np.flatnonzero(ones != 1)[0])
        return (f"array 'axis_requested' row {i} = {a['axis_requested'][i].tolist()} is not "
                f"along one favoured direction (exactly one non-zero component)")
    return None


def _check_constraint(h: dict, a: dict) -> str | None:
    """The header's constraint agrees with the arrays, and (3)-(4) hold where it exists."""
    con = h["constraint"]
    for key in ("u_max", "c", "c_scaled"):
        head = np.array(con[key], dtype=float)  # JSON null (no bound) reads as NaN
        differ = ~((head == a[key]) | (np.isnan(head) & np.isnan(a[key])))
        if differ.any():
            idx = tuple(int(i) for i in np.argwhere(differ)[0])
            at = "".join(f"[{i}]" for i in idx)
            return (f"header field constraint.{key}{at} = {head[idx]:.6g} disagrees with array "
                    f"{key!r} {list(idx)} = {a[key][idx]:.6g}")
    sc = scale_vector(float(con["length_scale"]))
    for j, axis in enumerate(AXIS_ORDER):
        exists = con["exists"][j]
        for key in ("c", "c_scaled"):
            finite = np.isfinite(a[key][:, j])
            if (exists and not finite.all()) or (not exists and finite.any()):
                return (f"array {key!r} column {j} ({axis.value}) is {a[key][:, j].tolist()}, "
                        f"but header field constraint.exists[{j}] = {str(exists).lower()}")
        if exists != bool(a["u_max"][j] > 0):
            return (f"header field constraint.exists[{j}] = {str(exists).lower()}, but "
                    f"u_max[{j}] = {a['u_max'][j]:.6g}")
        if not exists:
            continue
        if not np.allclose(a["c_scaled"][:, j], a["c"][:, j] * sc / sc[j], rtol=1e-12, atol=0):
            return (f"array 'c_scaled' column {j} is not 'c' made dimensionless with "
                    f"constraint.length_scale = {con['length_scale']:g} m")
        total = float(a["c_scaled"][:, j].sum())
        if not total < 1 + _SUM_SLACK:
            return (f"array 'c_scaled' column {j} ({axis.value}) sums to {total:.6g}; where "
                    f"u_max exists, condition (4) holds: the sum is < 1")
    return None


# Every field of an error-map file. The provenance fields besides preset and model hash are
# optional: synthetic maps (tests) and maps written before numerics were recorded lack some.
SCHEMA = Schema(
    what="error map", format=FORMAT, version=VERSION,
    fields=(
        Text("plane", choices=tuple(PLANES)),
        Section("constraint", (
            Numbers("u_max", (3,), 0, VELOCITY_MAX, VELOCITY_UNITS),
            Numbers("c", (3, 3), 0, None, nullable_items=True),
            Numbers("c_scaled", (3, 3), 0, 1, nullable_items=True),
            Numbers("exists", (3,), flags=True),
            Num("margin", 0, None),
            Num("length_scale", 0, 1, "m", lo_open=True),
            Exact("axes", [a.value for a in AXIS_ORDER]),
        )),
        made_on_section(
            Text("inverse_map_date", **ISO_DATE, required=False, nullable=True),
            dataclasses.replace(TIMING, required=False),
            # The drive strategy (maps.strategies); maps written before it was recorded lack
            # it and were measured with superpose.
            Text("drive", choices=DRIVES, required=False),
        ),
    ),
    arrays=(
        Array("grid_a", ("na",), -SPIN_MAX, SPIN_MAX, increasing=True),
        Array("grid_b", ("nb",), -SPIN_MAX, SPIN_MAX, increasing=True),
        velocities("requested", ("na", "nb", 3)),
        velocities("performed", ("na", "nb", 3)),
        velocities("axis_requested", ("m", 3)),
        velocities("axis_performed", ("m", 3)),
        velocities("axis_spread", ("m", 3), signed=False),
        velocities("u_max", (3,), signed=False),
        Array("c", (3, 3), 0, None, nan_ok=True),
        Array("c_scaled", (3, 3), 0, 1, nan_ok=True),
    ),
    minimum={"na": 2, "nb": 2, "m": 1},
    checks=(_check_grids, _check_constraint),
)


def shipped_errormaps(built: BuiltModel, planes: tuple[str, ...] | None = None
                      ) -> list[ErrorMapResult]:
    """The shipped error maps of ``built``'s preset (stickslip_mj/data), each checked against it.

    Args:
        built: the model in use.
        planes: the planes wanted, in this order (default all, by name); absent ones are skipped.

    Returns:
        The maps found, possibly none.

    Raises:
        UserError: a shipped map that is corrupt or was measured on another model.
    """
    planes = tuple(sorted(PLANES)) if planes is None else planes
    paths = [shipped("errormap", built.preset.name, plane) for plane in planes]
    return [ErrorMapResult.load(p, built=built) for p in paths if p.is_file()]


def shipped_constraint(preset: str, *, built: BuiltModel | None = None) -> Constraint | None:
    """(3)-(4) of the shipped error map of ``preset`` (the xy plane first), or None if none.

    Args:
        preset: the preset's name.
        built: the model in use, if it is built already (e.g. a navigation scene of the preset,
            which carries the robot's preset and model hash); default ``build_model(preset)``.

    Raises:
        UserError: the shipped map is corrupt or was measured on another model than the current.
    """
    built = build_model(preset) if built is None else built
    for plane in ("xy", *sorted(set(PLANES) - {"xy"})):
        if shipped("errormap", preset, plane).is_file():
            return shipped_errormaps(built, (plane,))[0].constraint
    return None
